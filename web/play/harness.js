// A dev harness for the player view: renders given JPEG frames, poses, intrinsics and game state,
// driven from tests (window.harness) or fed over Socket.IO (`?feed=/namespace`, bench/browser.py).
import { PlayerView } from './view.js';

const view = new PlayerView(document.getElementById('view'), { pixelRatio: 1 });
let drawn = null;
view.onFrameDrawn = (pose) => drawn?.(pose);

function bytesOf(data) {
  if (typeof data !== 'string') return data;
  const raw = atob(data);
  const out = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i += 1) out[i] = raw.charCodeAt(i);
  return out;
}

window.harness = {
  /** {intrinsics, offset, baseHeight, bounds, obstacles} */
  setup({ intrinsics, offset, baseHeight = 0, bounds, obstacles = [] }) {
    view.setCamera(intrinsics, offset, baseHeight);
    if (bounds) view.world.setBounds(bounds);
    view.world.setObstacles(obstacles);
  },
  /** Show one JPEG (bytes or base64) stamped with `pose`; resolves once it is drawn. */
  frame(jpeg, pose) {
    const done = new Promise((resolve) => {
      drawn = resolve;
    });
    view.pushFrame(bytesOf(jpeg), pose);
    return done;
  },
  game: (state) => view.setGame(state),
  markers: (list) => view.world.setMarkers(list),
  overlay(visible) {
    view.world.group.visible = visible;
    view.zombies.group.visible = visible;
  },
  /** Resolves after `n` more animation frames. */
  frames(n = 2) {
    return new Promise((resolve) => {
      const step = () => (--n <= 0 ? resolve() : requestAnimationFrame(step));
      requestAnimationFrame(step);
    });
  },
  stats: () => view.stats.summary(),
  resetStats: () => view.stats.reset(),
  view,
};

const feed = new URLSearchParams(location.search).get('feed');
if (feed) {
  const { io } = await import('socket.io-client');
  const socket = io(feed, { transports: ['websocket'] });
  socket.on('camera', (camera) => window.harness.setup(camera));
  socket.on('game', (state) => view.setGame(state));
  // A frame: (header {pose: {x, y, yaw}}, JPEG bytes); the ack releases the next one.
  socket.on('frame', (header, bytes, ack) => {
    view.pushFrame(bytes, header.pose);
    ack?.();
  });
}
view.start();
document.body.dataset.ready = 'true';
