// The player page (/play): the player (view, HUD, controls, sounds) wired to `/game`.
// Server -> page: `welcome`, `snapshot`, `pose` (the own robot, as soon as it is tracked),
// `events`, `world`, `game_over`, `released`, and the
// robot's video as `frame` (header {pose: {x, y, yaw} | [x, y, yaw]}, JPEG bytes, ack) with the
// relay's `camera_info` (intrinsics for the stream's size) and `video {status, reason}`.
// Page -> server: `drive {left, right}` at 20 Hz, `fire`, `ready`; each acked.
import { io } from 'socket.io-client';

import { createPlayer } from './player.js';
import { cameraFromWelcome } from './snapshot.js';
import { noteInsecureContext } from '../shared/secure.js';

noteInsecureContext({ overlay: true });

let socket = null;
let attempt = 0;
let inputSent = 0;

const player = createPlayer(document.getElementById('stage'), {
  onDrive(left, right) {
    if (!socket?.connected) return;
    const sent = performance.now();
    socket.emit('drive', { left, right }, () => {
      inputSent += 1;
      player.inputLatency(performance.now() - sent); // the round trip of one drive command
    });
  },
  onFire() {
    socket?.emit('fire');
  },
});

// The frame's stamped pose {x, y, yaw, t} (t: the capture time on the server's clock), or null.
function poseOf(header) {
  const p = header?.pose;
  const [x, y, yaw] = Array.isArray(p) ? p : [p?.x, p?.y, p?.yaw];
  if (!(Number.isFinite(x) && Number.isFinite(y) && Number.isFinite(yaw))) return null;
  return { x, y, yaw, t: Number.isFinite(header.t) ? header.t : null };
}

socket = io('/game', { transports: ['websocket'] });
socket.on('connect', () => {
  attempt = 0;
  player.link({ socket: 'connected' });
});
socket.on('connect_error', (err) => player.link({ socket: 'offline', reason: err.message }));
socket.on('disconnect', () => player.link({ socket: 'reconnecting', attempt }));
socket.io.on('reconnect_attempt', (n) => {
  attempt = n;
  player.link({ socket: 'reconnecting', attempt });
});
socket.on('welcome', (/** @type {import('../shared/wire.js').Welcome} */ welcome) => {
  const camera = cameraFromWelcome(welcome.camera);
  if (camera) player.camera(camera);
  if (welcome.world) player.world(welcome.world, welcome.player);
  if (welcome.snapshot) player.game(welcome.snapshot);
  socket.emit('ready');
});
socket.on('camera_info', (/** @type {import('../shared/wire.js').CameraInfo} */ info) => {
  const camera = cameraFromWelcome(info); // the relay's intrinsics for the stream's size
  if (camera) player.camera(camera);
});
socket.on('video', (video) => player.video(video)); // the robot camera lost, back, ...
socket.on('world', (world) => player.world(world));
socket.on('snapshot', (snapshot) => player.game(snapshot));
socket.on('pose', (message) => player.pose(message));
socket.on('events', (/** @type {import('../shared/wire.js').GameEvent[]} */ events) => {
  for (const e of Array.isArray(events) ? events : []) player.event(e);
});
socket.on('frame', (header, bytes, ack) => {
  const pose = poseOf(header);
  if (bytes instanceof ArrayBuffer) player.frame(bytes, pose); // no pose: the last one stays
  if (typeof ack === 'function') ack();
});
socket.on('game_over', (/** @type {import('../shared/wire.js').GameEvent} */ over) => {
  const why = over.reason === 'shutdown' ? 'the server is stopping: ' : '';
  player.link({ socket: 'connected', frozen: `${why}game over: score ${over.score ?? 0}` });
  if (over.register) setTimeout(() => location.assign(over.register), 3000);
});
// Why a seat went back, in the player's words (arena.access.seats' release reasons).
const RELEASED = {
  kicked: 'the operator took your robot back',
  not_ready: 'you did not say ready in time',
  left: 'you left the game',
  game_over: 'the game is over',
};
socket.on('released', (/** @type {{reason?: string}} */ { reason } = {}) => {
  player.link({ socket: 'offline', reason: `your robot was released: ${RELEASED[reason] ?? reason}` });
});
window.arenaPlayer = { player, socket, inputs: () => inputSent };
document.body.dataset.ready = 'true';
