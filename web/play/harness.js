// A dev harness for the player view: renders given JPEG frames, poses, intrinsics and game state,
// driven from tests (window.harness) or fed over Socket.IO (`?feed=/namespace`, bench/browser.py).
import { cameraPose, projectPoint } from './camera.js';
import { createPlayer } from './player.js';
import { PlayerView } from './view.js';

// `?hud=1`: the whole player (HUD, controls, sounds) with its input recorded in `harness.inputs`.
const params = new URLSearchParams(location.search);
const inputs = [];
const canvas = document.getElementById('view');
let player = null;
if (params.get('hud')) {
  canvas.remove();
  player = createPlayer(document.getElementById('stage'), {
    pixelRatio: 1,
    adaptive: params.get('adaptive') !== '0',
    onDrive: (left, right) => inputs.push({ t: performance.now(), left, right }),
    onFire: () => inputs.push({ t: performance.now(), fire: true }),
  });
}
// Registration tests measure pixels: `?adaptive=0` keeps the drawing buffer at full resolution.
const adaptive = params.get('adaptive') !== '0';
const view = player ? player.view : new PlayerView(canvas, { pixelRatio: 1, adaptive });
view.decoder = params.get('decoder') ?? 'auto'; // or 'bitmap', 'imagedecoder' (video.js)
let drawn = null;
const previous = view.onFrameDrawn;
view.onFrameDrawn = (pose) => {
  previous?.(pose);
  drawn?.(pose);
};

function bytesOf(data) {
  if (typeof data !== 'string') return data;
  const raw = atob(data);
  const out = new Uint8Array(raw.length);
  for (let i = 0; i < raw.length; i += 1) out[i] = raw.charCodeAt(i);
  return out;
}

window.harness = {
  /** {intrinsics, offset, baseHeight, bounds, obstacles} */
  setup(camera) {
    if (player) {
      player.link({ socket: 'connected' });
      return player.camera(camera);
    }
    const { intrinsics, offset, baseHeight = 0, bounds, obstacles = [] } = camera;
    view.setCamera(intrinsics, offset, baseHeight);
    if (bounds) view.world.setBounds(bounds);
    view.world.setObstacles(obstacles);
    view.invalidate();
  },
  /** Show one JPEG (bytes or base64) stamped with `pose`; resolves once it is drawn. */
  frame(jpeg, pose) {
    const done = new Promise((resolve) => {
      drawn = resolve;
    });
    view.pushFrame(bytesOf(jpeg), pose);
    return done;
  },
  game: (state) => (player ? player.game(state) : view.setGame(state)),
  player,
  inputs,
  markers: (list) => {
    view.world.setMarkers(list);
    view.invalidate();
  },
  overlay(visible) {
    view.world.group.visible = visible;
    view.zombies.group.visible = visible;
    view.invalidate();
  },
  /** Resolves after `n` more animation frames. */
  frames(n = 2) {
    return /** @type {Promise<void>} */ (new Promise((resolve) => {
      const step = () => (--n <= 0 ? resolve() : requestAnimationFrame(step));
      requestAnimationFrame(step);
    }));
  },
  stats: () => ({
    ...view.stats.summary(view.pacer.refreshMs),
    resolution_scale: view.governor?.scale ?? 1,
    render_interval: view.pacer.interval,
    refresh_ms: view.pacer.refreshMs,
  }),
  /** How many zombies stand (their middle) inside the view of the frame on screen. */
  zombiesOnScreen() {
    const pose = cameraPose(view.pose, view.offset, view.baseHeight);
    let n = 0;
    for (const z of view.zombies.records.values()) {
      const p = projectPoint([z.x, z.y, 0.1], pose, view.view);
      if (p && p[0] >= 0 && p[1] >= 0 && p[0] < view.view.width && p[1] < view.view.height) n += 1;
    }
    return n;
  },
  /** The WebGL implementation (software rendering shows as SwiftShader). */
  renderer() {
    const gl = view.renderer.getContext();
    const info = gl.getExtension('WEBGL_debug_renderer_info');
    return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  },
  resetStats: () => view.stats.reset(),
  view,
};

const feed = params.get('feed');
if (feed) {
  const { io } = await import('socket.io-client');
  const socket = io(feed, { transports: ['websocket'] });
  socket.on('camera', (camera) => window.harness.setup(camera));
  socket.on('world', ({ world, player: id }) => player?.world(world, id));
  socket.on('game', (state) => window.harness.game(state));
  // A frame: (header {pose: {x, y, yaw}}, JPEG bytes); the ack releases the next one.
  socket.on('frame', (header, bytes, ack) => {
    view.pushFrame(bytes, header.pose);
    ack?.();
  });
}
if (!player) view.start();
document.body.dataset.ready = 'true';
