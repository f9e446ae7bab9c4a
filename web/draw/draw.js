// The drawing page: draw strokes on a canvas scaled to the arena (the paper marked), send them
// to the robots with Done, watch the robots draw them live, see planned vs driven at the end.
import {
  addPoint, canvasSize, drawable, makeView, pointsOffPaper,
} from './geometry.js';
import { noteInsecureContext } from '../shared/secure.js';

noteInsecureContext({ page: 'draw' });

const POLL_MS = 200;
const canvas = /** @type {HTMLCanvasElement} */ (document.getElementById('canvas'));
const ctx = canvas.getContext('2d');
const message = document.getElementById('message');
const robotsLabel = document.getElementById('robots');

// A robot's own drawing link is /draw#token=...: the fragment never reaches a server or its logs;
// the page sends the token with each call and draws and quits with that robot alone.
const drawToken = new URLSearchParams(window.location.hash.slice(1)).get('token');

const state = {
  setup: null,
  view: null,
  strokes: [], // world metres, as drawn
  sent: null, // strokes as the server took them (clipped), while a drawing runs
  drawing: null, // the stroke under the pointer
  progress: null,
  poses: {},
  traces: {}, // robot -> list of runs (pen-down point lists) seen during the run
  polling: null,
};

function say(text) {
  message.textContent = text;
}

async function api(method, url, body) {
  const response = await fetch(url, {
    method,
    headers: {
      ...(body ? { 'Content-Type': 'application/json' } : {}),
      ...(drawToken ? { 'X-Draw-Token': drawToken } : {}),
    },
    body: body ? JSON.stringify(body) : undefined,
    credentials: 'same-origin',
  });
  const data = await response.json().catch(() => ({}));
  if (!response.ok) throw new Error(data.error || `HTTP ${response.status}`);
  return data;
}

async function init() {
  try {
    state.setup = await api('GET', '/api/draw');
  } catch (err) {
    say(`Cannot draw here: ${err.message}.`);
    for (const id of ['clear', 'done', 'quit']) {
      /** @type {HTMLButtonElement} */ (document.getElementById(id)).disabled = true;
    }
    return;
  }
  const { paper, area } = state.setup;
  if (!paper) {
    say('No paper is set: put missions.paper_m (or missions.area_m) in arena.toml.');
    return;
  }
  const box = area || paper;
  const [width, height] = canvasSize(box, Math.min(1000, window.innerWidth - 80), 620);
  canvas.width = width;
  canvas.height = height;
  state.view = makeView(box, width, height);
  const { drawer } = state.setup;
  document.getElementById('operator-note').hidden = state.setup.operator || Boolean(drawer);
  if (drawer) {
    robotsLabel.textContent = state.setup.robots.length
      ? `robot: ${drawer}` : `${drawer} is not connected or not seen by the camera`;
  } else {
    robotsLabel.textContent = state.setup.robots.length
      ? `robots: ${state.setup.robots.join(', ')}`
      : 'no robot is connected and seen by the camera';
  }
  redraw();
  poll();
}

function pointerWorld(event) {
  const rect = canvas.getBoundingClientRect();
  const px = ((event.clientX - rect.left) * canvas.width) / rect.width;
  const py = ((event.clientY - rect.top) * canvas.height) / rect.height;
  return state.view.toWorld(px, py);
}

canvas.addEventListener('pointerdown', (event) => {
  if (!state.view || running()) return;
  canvas.setPointerCapture(event.pointerId);
  state.drawing = addPoint([], pointerWorld(event));
  state.strokes.push(state.drawing);
  redraw();
});
canvas.addEventListener('pointermove', (event) => {
  if (!state.drawing) return;
  addPoint(state.drawing, pointerWorld(event));
  redraw();
});
for (const kind of ['pointerup', 'pointercancel']) {
  canvas.addEventListener(kind, () => {
    if (state.drawing && state.drawing.length < 2) state.strokes.pop();
    state.drawing = null;
    const off = pointsOffPaper(state.strokes, state.setup.paper);
    if (off) say(`${off} point(s) are beyond the paper: they will be clipped.`);
    redraw();
  });
}

function running() {
  const s = state.progress && state.progress.state;
  return s === 'running' || s === 'paused';
}

document.getElementById('clear').addEventListener('click', () => {
  if (running()) {
    say('The robots are drawing: Quit stops them first.');
    return;
  }
  state.strokes = [];
  state.sent = null;
  state.traces = {};
  document.getElementById('result').hidden = true;
  say('');
  redraw();
});

document.getElementById('done').addEventListener('click', async () => {
  const strokes = drawable(state.strokes);
  if (!strokes.length) {
    say('Draw something first.');
    return;
  }
  try {
    const answer = await api('POST', '/api/drawings', { strokes });
    state.sent = answer.clipped;
    state.traces = {};
    document.getElementById('result').hidden = true;
    const clipped = answer.outside_points
      ? ` ${answer.outside_points} point(s) beyond the paper were clipped.` : '';
    const shares = Object.entries(answer.robots).map(([r, n]) => `${r}: ${n}`).join(', ');
    say(`Drawing ${answer.clipped.length} stroke(s) (${shares}).${clipped}`);
  } catch (err) {
    say(`Not sent: ${err.message}`);
  }
});

document.getElementById('quit').addEventListener('click', async () => {
  if (state.setup && state.setup.drawer) {
    // The person at the robot: it stops now, drawing or not, and the page stays for the next one.
    try {
      await api('POST', '/api/draw/quit');
      await refresh(); // the page knows the drawing has ended before it says so (Clear works)
      say(`Stopped ${state.setup.drawer}.`);
    } catch (err) {
      say(`Could not stop ${state.setup.drawer}: ${err.message}`);
    }
    return;
  }
  if (running()) {
    try {
      await api('POST', '/api/missions/abort');
    } catch (err) {
      say(`Could not stop the robots: ${err.message}`);
      return;
    }
  }
  window.location.href = '/';
});

// The missions' state and the robots' poses, now.
async function refresh() {
  const [progress, robots] = await Promise.all([
    api('GET', '/api/missions'),
    api('GET', '/api/robots'),
  ]);
  const wasRunning = running();
  state.progress = progress;
  state.poses = Object.fromEntries(
    robots.robots.filter((r) => r.pose).map((r) => [r.name, r.pose.pose]),
  );
  if (progress.kind === 'drawing' && running()) trace(progress);
  if (wasRunning && !running()) finished(progress);
  redraw();
}

async function poll() {
  try {
    await refresh();
  } catch (err) {
    say(`Lost the server: ${err.message}`);
  }
  state.polling = setTimeout(poll, POLL_MS);
}

function trace(progress) {
  for (const robot of progress.robots) {
    const pose = state.poses[robot.robot];
    const runs = (state.traces[robot.robot] ||= [[]]);
    if (robot.pen_down && pose) runs[runs.length - 1].push([pose.x, pose.y]);
    else if (runs[runs.length - 1].length) runs.push([]);
  }
}

function finished(progress) {
  const outcome = progress.state;
  say(outcome === 'done' ? 'Done: every stroke is drawn.' : `Stopped: ${progress.reason || outcome}.`);
  const image = progress.last_run && progress.last_run.image;
  if (image) showImage(image);
  else setTimeout(async () => {
    const again = await api('GET', '/api/missions');
    if (again.last_run && again.last_run.image) showImage(again.last_run.image);
  }, 1000);
}

function showImage(url) {
  /** @type {HTMLImageElement} */ (document.getElementById('result-image')).src = `${url}?t=${Date.now()}`;
  document.getElementById('result').hidden = false;
}

function line(points, style, width) {
  if (points.length < 2) return;
  ctx.strokeStyle = style;
  ctx.lineWidth = width;
  ctx.beginPath();
  points.forEach(([x, y], i) => {
    const [px, py] = state.view.toCanvas(x, y);
    if (i === 0) ctx.moveTo(px, py);
    else ctx.lineTo(px, py);
  });
  ctx.stroke();
}

function redraw() {
  if (!state.view) return;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const [x0, y0, x1, y1] = state.setup.paper;
  const [ax, ay] = state.view.toCanvas(x0, y1);
  const [bx, by] = state.view.toCanvas(x1, y0);
  ctx.fillStyle = '#ffffff';
  ctx.fillRect(ax, ay, bx - ax, by - ay);
  ctx.strokeStyle = '#888';
  ctx.lineWidth = 1;
  ctx.strokeRect(ax, ay, bx - ax, by - ay);
  const done = new Set();
  const current = new Set();
  for (const robot of (state.progress && state.progress.robots) || []) {
    for (const k of robot.strokes_done) done.add(k);
    if (robot.stroke !== null && robot.stroke !== undefined) current.add(robot.stroke);
  }
  for (const stroke of state.strokes) line(stroke, '#222', 3);
  if (state.sent && running()) {
    state.sent.forEach((stroke, k) => {
      if (done.has(k)) line(stroke, '#2a9d2a', 5);
      else if (current.has(k)) line(stroke, '#e0a000', 5);
    });
  }
  for (const runs of Object.values(state.traces)) for (const run of runs) line(run, '#d02020', 2);
  for (const [name, pose] of Object.entries(state.poses)) {
    const [px, py] = state.view.toCanvas(pose.x, pose.y);
    ctx.fillStyle = '#1060d0';
    ctx.beginPath();
    ctx.arc(px, py, 6, 0, 2 * Math.PI);
    ctx.fill();
    ctx.fillText(name, px + 8, py - 8);
  }
}

init().catch((err) => say(`Cannot load the drawing set-up: ${err.message}`));
