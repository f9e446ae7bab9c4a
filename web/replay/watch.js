// The replay's player view (/play?robot=NAME on `arena replay`): the player page's own view, HUD
// and sounds, fed by the replay's read-only `/game` (what that robot's player got live: welcome,
// snapshots, events, the robot's pose, its recorded video as `frame`s, each acked, and the end of
// its game), with the replay's play/pause, speed and seek (GET/POST /api/replay). Nothing here
// drives a robot, and the end of a game leads nowhere (live, it leads to the register page).
import { io } from 'socket.io-client';

import { $, getJson, postJson } from '../shared/common.js';
import { createPlayer } from '../play/player.js';
import { cameraFromWelcome } from '../play/snapshot.js';
import { seekSlider, showReplayState } from './bar.js';

const player = createPlayer(/** @type {HTMLElement} */ ($('stage')), {});
let state = null;
let frames = 0;
/** Where the replay was when its game ended (a seek back before it shows the game again). */
let overAt = null;

function poseOf(header) {
  const p = header?.pose;
  if (!(Number.isFinite(p?.x) && Number.isFinite(p?.y) && Number.isFinite(p?.yaw))) return null;
  return { x: p.x, y: p.y, yaw: p.yaw, t: Number.isFinite(header.t) ? header.t : null };
}

function show(next) {
  state = next;
  document.body.dataset.paused = String(next.paused);
  const speed = /** @type {HTMLSelectElement} */ ($('watch-speed'));
  showReplayState(next, { play: $('watch-play'), position: $('watch-position'), speed });
  seek.show(next);
  if (overAt !== null && next.position_s < overAt - 0.5) gameOn();
}

// The game as recorded again (a seek back before its end): no longer frozen on its end.
function gameOn() {
  overAt = null;
  delete document.body.dataset.over;
  player.link({ socket: 'connected' });
}

const seek = seekSlider(/** @type {HTMLInputElement} */ ($('watch-seek')), $('watch-position'), (s) => control({ seek_s: s }));

async function control(body) {
  const answer = await postJson('/api/replay', body);
  if (answer.ok) show(answer.body);
}

async function poll() {
  const answer = await getJson('/api/replay');
  if (answer.ok) show(answer.body);
  return answer.ok ? answer.body : null;
}

async function start() {
  let robot = new URLSearchParams(location.search).get('robot');
  if (!robot) {
    const replay = await poll();
    robot = replay?.video_robots?.[0] ?? null;
    if (!robot) {
      player.link({ socket: 'offline', reason: 'no robot video in this recording: open /play?robot=NAME' });
      return;
    }
    history.replaceState(null, '', `?robot=${encodeURIComponent(robot)}`);
  }
  $('watch-robot').textContent = robot;
  const socket = io('/game', { transports: ['websocket'], auth: { robot } });
  socket.on('connect', () => player.link({ socket: 'connected' }));
  socket.on('connect_error', (err) => player.link({ socket: 'offline', reason: err.message }));
  socket.on('disconnect', () => player.link({ socket: 'reconnecting', attempt: 0 }));
  socket.on('welcome', (welcome) => {
    const camera = cameraFromWelcome(welcome.camera);
    if (camera) player.camera(camera);
    if (welcome.world) player.world(welcome.world, welcome.player ?? undefined);
    if (welcome.snapshot) player.game(welcome.snapshot);
  });
  socket.on('camera_info', (info) => {
    const camera = cameraFromWelcome(info);
    if (camera) player.camera(camera);
  });
  socket.on('video', (video) => player.video(video));
  socket.on('world', (world) => player.world(world));
  socket.on('snapshot', (snapshot) => player.game(snapshot));
  socket.on('pose', (message) => player.pose(message));
  socket.on('events', (events) => {
    for (const e of Array.isArray(events) ? events : []) player.event(e);
  });
  socket.on('frame', (header, bytes, ack) => {
    if (bytes instanceof ArrayBuffer) {
      frames += 1;
      player.frame(bytes, poseOf(header));
    }
    if (typeof ack === 'function') ack();
  });
  socket.on('game_over', (over) => {
    overAt = state?.position_s ?? 0;
    document.body.dataset.over = String(over?.score ?? 0);
    player.link({ socket: 'connected', frozen: `game over: score ${over?.score ?? 0}` });
  });
  window.arenaReplay = { player, socket, frames: () => frames };
}

$('watch-play').addEventListener('click', () => control({ paused: !state?.paused }));
$('watch-speed').addEventListener('change', (e) => control({ speed: Number(/** @type {HTMLSelectElement} */ (e.target).value) }));
poll();
setInterval(poll, 500);
start().then(() => { document.body.dataset.ready = 'true'; });
