// The player page's parts put together on a root element: the view, the HUD, the controls, the
// sounds and a mute toggle. Transport-free: the page's socket code calls `camera`, `frame`, `game`
// and `event`, and receives the player's input through `onDrive(left, right)` and `onFire()`.
import { Sounds } from './audio.js';
import { createControls } from './controls.js';
import { Hud } from './hud.js';
import { PlayerView } from './view.js';

function el(tag, className, parent) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  parent.append(node);
  return node;
}

export function createPlayer(root, { onDrive, onFire, maxWheel = 10, pixelRatio, adaptive } = {}) {
  root.classList.add('stage');
  const canvas = el('canvas', '', root);
  canvas.id = 'view';
  const view = new PlayerView(canvas, { ...(pixelRatio ? { pixelRatio } : {}), adaptive });
  const hud = new Hud(el('div', '', root));
  const touch = el('div', 'touch', root);
  const joystick = el('div', 'joystick', touch);
  el('div', '', joystick);
  const fireButton = el('button', 'fire', touch);
  fireButton.textContent = 'FIRE';
  const mute = el('button', 'mute', root);
  const sounds = new Sounds();
  const showMute = () => {
    mute.textContent = sounds.muted ? 'Sound off' : 'Sound on';
  };
  showMute();
  mute.addEventListener('click', (event) => {
    event.stopPropagation();
    sounds.unlock();
    sounds.toggleMute();
    showMute();
  });
  for (const type of ['pointerdown', 'keydown']) {
    window.addEventListener(type, () => sounds.unlock(), { once: true });
  }

  const state = { robot: { x: 0, y: 0, yaw: 0 }, zombies: [], robots: [], link: { socket: 'connecting' } };
  state.inputMs = Number.NaN;
  let lastVideo = performance.now();
  const fire = () => {
    sounds.shot();
    onFire?.();
  };
  const stopControls = createControls({
    onDrive: (left, right) => onDrive?.(left, right),
    onFire: fire,
    view: canvas,
    joystick,
    fireButton,
    maxWheel,
  });

  view.onFrameDrawn = (pose) => {
    state.robot = pose;
    lastVideo = performance.now();
  };
  const tick = () => {
    if (!running) return;
    const summary = view.stats.arrivalMs.n ? view.stats.summary() : null;
    hud.setLink(
      { ...state.link, videoAgeMs: performance.now() - lastVideo },
      summary?.arrival_to_screen_ms.p50,
      state.inputMs,
    );
    hud.draw(state.robot, state.zombies, view.view, state.robots);
    setTimeout(tick, 100); // the HUD's text and minimap at 10 Hz: cheap, off the render path
  };
  let running = true;
  view.start();
  tick();

  return {
    view,
    hud,
    sounds,
    /** On join: the robot camera, the arena bounds and obstacles. */
    camera({ intrinsics, offset, baseHeight, bounds, obstacles = [] }) {
      view.setCamera(intrinsics, offset, baseHeight);
      if (bounds) {
        view.world.setBounds(bounds);
        hud.setArena(bounds, obstacles);
      }
      view.world.setObstacles(obstacles);
    },
    frame: (bytes, pose, arrival) => view.pushFrame(bytes, pose, arrival),
    /** A snapshot: {zombies, bullets, pickups, robots, player: {lives, score, round, ...}}. */
    game(snapshot) {
      view.setGame(snapshot);
      if (snapshot.zombies) state.zombies = snapshot.zombies;
      if (snapshot.robots) state.robots = snapshot.robots;
      if (snapshot.player) hud.setPlayer(snapshot.player);
    },
    /** Events: {type: 'hit', source: {x, y}} | {type: 'kill'} | {type: 'pickup'} | {type: 'round'}. */
    event(e) {
      if (e.type === 'hit') {
        hud.hit(state.robot, e.source ?? state.robot);
        sounds.hit();
      } else if (e.type === 'kill') sounds.kill();
      else if (e.type === 'pickup') sounds.pickup();
      else if (e.type === 'round') sounds.round();
    },
    /** Connection: {socket, frozen, attempt}; input round trip in ms. */
    link(link) {
      state.link = link;
    },
    inputLatency(ms) {
      state.inputMs = ms;
    },
    stop() {
      running = false;
      view.stop();
      stopControls();
    },
  };
}
