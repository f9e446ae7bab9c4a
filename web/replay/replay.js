// The replay console: the recorded robots on the arena map (from /state, exactly as live), and the
// controls of GET/POST /api/replay (play/pause, speed, seek).
import { io } from 'socket.io-client';
import { $, el, getJson, postJson } from '../shared/common.js';
import { drawMap } from '../operator/console-map.js';
import { seekSlider, showReplayState } from './bar.js';
import { poseBounds } from './logic.js';

const poses = new Map();
let state = null;

function render() {
  const bounds = poseBounds([...poses.values()].map((p) => p.pose));
  drawMap($('map'), { world: { bounds, obstacles: [] }, snapshot: null, poses, now: null });
  const rows = [...poses.entries()].sort(([a], [b]) => a.localeCompare(b)).map(([name, p]) =>
    el('tr', '', {}, [
      el('td', name),
      el('td', p.pose.x.toFixed(3)),
      el('td', p.pose.y.toFixed(3)),
      el('td', ((p.pose.yaw * 180) / Math.PI).toFixed(1)),
      el('td', p.source),
    ]));
  /** @type {HTMLTableElement} */ ($('robots')).tBodies[0].replaceChildren(...rows);
}

// Each robot with recorded video: its player's view (/play?robot=NAME), once.
function showViews(robots) {
  const links = $('view-links');
  if (links.dataset.robots === robots.join(',')) return;
  links.dataset.robots = robots.join(',');
  links.replaceChildren(...robots.flatMap((robot) => [
    ', ',
    el('a', `${robot}'s player view`, { href: `/play?robot=${encodeURIComponent(robot)}` }),
  ]));
}

function show(next) {
  state = next;
  showViews(next.video_robots ?? []);
  $('file').textContent = next.file;
  const speed = /** @type {HTMLSelectElement} */ ($('speed'));
  showReplayState(next, { play: $('play'), position: $('position'), speed });
  seek.show(next);
}

const seek = seekSlider(/** @type {HTMLInputElement} */ ($('seek')), $('position'), (s) => control({ seek_s: s }));

async function control(body) {
  const answer = await postJson('/api/replay', body);
  if (answer.ok) show(answer.body);
  else $('link').textContent = `could not change the replay: ${answer.body.error ?? answer.status}`;
}

// Poses come far more often than a screen refreshes: draw once per animation frame.
let drawPending = false;
function applyPoses(list) {
  for (const p of list ?? []) poses.set(p.robot, p);
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => { drawPending = false; render(); });
}

const socket = io('/state', { transports: ['websocket'] });
socket.on('connect', () => { $('link').textContent = 'replaying'; $('link').dataset.state = 'live'; });
socket.on('disconnect', () => { $('link').textContent = 'reconnecting…'; $('link').dataset.state = 'lost'; });
socket.on('snapshot', (snap) => { poses.clear(); applyPoses(snap.poses); });
socket.on('diff', (diff) => applyPoses(diff.poses));

$('play').addEventListener('click', () => control({ paused: !state?.paused }));
$('speed').addEventListener('change', (e) => control({ speed: Number(/** @type {HTMLSelectElement} */ (e.target).value) }));

async function poll() {
  const answer = await getJson('/api/replay');
  if (answer.ok) show(answer.body);
  else $('link').textContent = 'the replay server does not answer';
}
poll();
setInterval(poll, 500);
