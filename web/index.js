// Landing page: server health, a live Socket.IO link, and the high-score table.
import { io } from "socket.io-client";

const $ = (id) => document.getElementById(id);

async function refreshHealth() {
  try {
    const response = await fetch("/health");
    const health = await response.json();
    $("server-status").textContent = health.status;
    $("database-status").textContent = health.database;
    $("database-status").dataset.state = health.database;
  } catch {
    $("server-status").textContent = "unreachable";
  }
}

function cell(text) {
  const td = document.createElement("td");
  td.textContent = text; // never innerHTML: nicknames are user input
  return td;
}

async function refreshScores() {
  const players = $("players").value;
  const response = await fetch(`/api/highscores?players=${players}&limit=10`);
  const body = await response.json();
  const rows = $("scores").querySelector("tbody");
  rows.replaceChildren();
  (body.scores || []).forEach((score, index) => {
    const tr = document.createElement("tr");
    tr.append(
      cell(String(index + 1)),
      cell(score.nickname),
      cell(String(score.score)),
      cell(new Date(score.created_at).toLocaleString()),
    );
    rows.append(tr);
  });
  $("scores-empty").hidden = rows.children.length > 0;
}

const socket = io({ transports: ["websocket"] });
socket.on("connect", () => { $("socket-status").textContent = "connected"; });
socket.on("disconnect", () => { $("socket-status").textContent = "disconnected"; });

$("players").addEventListener("change", refreshScores);
refreshHealth();
refreshScores();
setInterval(refreshHealth, 5000);
