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

// Live state: /state sends a full snapshot on connect, then diffs (latest value per key).
const live = { poses: new Map(), camera_stats: new Map(), link_state: new Map() };
const keyOf = { poses: "robot", camera_stats: "camera", link_state: "robot" };

function merge(update, replace) {
  for (const [topic, map] of Object.entries(live)) {
    if (replace) map.clear();
    for (const value of update[topic] || []) map.set(value[keyOf[topic]], value);
  }
  renderLive();
}

function row(cells) {
  const tr = document.createElement("tr");
  tr.append(...cells.map(cell));
  return tr;
}

function renderLive() {
  const cameras = [...live.camera_stats.values()].map((s) => row([
    s.camera, s.detail ? `${s.status}: ${s.detail}` : s.status, s.fps.toFixed(1), `${s.latency_ms.toFixed(0)} ms`, String(s.markers_seen),
  ]));
  $("cameras").querySelector("tbody").replaceChildren(...cameras);
  const names = new Set([...live.poses.keys(), ...live.link_state.keys()]);
  const robots = [...names].sort().map((name) => {
    const pose = live.poses.get(name);
    const link = live.link_state.get(name);
    return row([
      name,
      pose ? pose.pose.x.toFixed(3) : "–",
      pose ? pose.pose.y.toFixed(3) : "–",
      pose ? (pose.pose.yaw * 180 / Math.PI).toFixed(1) : "–",
      pose ? (pose.stale ? `${pose.source} (stale)` : pose.source) : "–",
      link ? (link.connected ? "connected" : "offline") : "–",
    ]);
  });
  $("robots").querySelector("tbody").replaceChildren(...robots);
  $("live-empty").hidden = cameras.length + robots.length > 0;
}

const socket = io({ transports: ["websocket"] });
socket.on("connect", () => { $("socket-status").textContent = "connected"; });
socket.on("disconnect", () => { $("socket-status").textContent = "disconnected"; });
const state = io("/state", { transports: ["websocket"] });
state.on("snapshot", (snapshot) => merge(snapshot, true));
state.on("diff", (diff) => merge(diff, false));

$("players").addEventListener("change", refreshScores);
refreshHealth();
refreshScores();
setInterval(refreshHealth, 5000);
