// The player page's parts put together on a root element: the view, the HUD, the controls, the
// sounds and a mute toggle. Transport-free: the page's socket code calls `camera`, `frame`, `game`
// and `event`, and receives the player's input through `onDrive(left, right)` and `onFire()`.
import { Sounds } from './audio.js';
import { createControls } from './controls.js';
import { Hud } from './hud.js';
import { videoDetail, videoText, videoUpdate } from './hud-logic.js';
import { bulletRows, eventActions, worldFromSnapshot, zombieRows } from './snapshot.js';
import { PlayerView } from './view.js';

function el(tag, className, parent) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  parent.append(node);
  return node;
}

const VIDEO_STALE_MS = 1000; // no video frame drawn for this long: the minimap takes `pose`

/**
 * @param {HTMLElement} root
 * @param {{onDrive?: (left: number, right: number) => void, onFire?: () => void, maxWheel?: number,
 *   pixelRatio?: number, adaptive?: boolean}} [options]
 */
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
  state.video = null; // the relay's camera status (hud-logic videoUpdate)
  state.world = worldFromSnapshot({ bounds: null });
  state.me = null; // this player's id in the snapshots
  state.cooldownS = 0.4;
  state.firedAt = -Infinity;
  const zombieBuffer = [];
  const bulletBuffer = [];
  let lastVideo = performance.now();
  const fire = () => {
    sounds.shot();
    state.firedAt = performance.now();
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
    const now = performance.now();
    hud.setLink(
      {
        ...state.link,
        camera: videoText(state.video, now),
        detail: videoDetail(state.video),
        videoAgeMs: now - lastVideo,
      },
      // The last 2 s of video (not the whole history, and without sorting every ring at 10 Hz).
      view.stats.recentArrivalMs(30),
      state.inputMs,
    );
    hud.draw(state.robot, state.zombies, view.view, state.robots);
    const wait = state.cooldownS * 1000 * (state.rapid ? 0.35 : 1);
    hud.setCooldown(1 - (performance.now() - state.firedAt) / wait);
    setTimeout(tick, 100); // the HUD's text and minimap at 10 Hz: cheap, off the render path
  };
  let running = true;
  view.start();
  tick();

  return {
    view,
    hud,
    sounds,
    /**
     * On join: the robot camera; `bounds` and view-shaped `obstacles` optional (else `world`);
     * `calibrated: false` (an assumed pinhole) is said on the HUD with its `reason`.
     * @param {{intrinsics: object, offset: object, baseHeight: number, bounds?: object,
     *   obstacles?: object[], calibrated?: boolean, reason?: string}} camera
     */
    camera({ intrinsics, offset, baseHeight, bounds, obstacles, calibrated = true, reason = '' }) {
      view.setCamera(intrinsics, offset, baseHeight);
      hud.setNote(calibrated ? '' : 'Camera not calibrated: the game is drawn approximately', reason);
      if (bounds) this.arena(bounds, obstacles ?? []);
    },
    /**
     * The relay's `video {status, reason}`: the robot camera going away and coming back.
     * @param {import('../shared/wire.js').VideoStatus} message
     */
    video(message) {
      state.video = videoUpdate(state.video, message ?? {}, performance.now());
    },
    /**
     * The game's static world (arena/game world_snapshot) and this player's id.
     * @param {import('../shared/wire.js').GameWorld} world
     * @param {string} [playerId]
     */
    world(world, playerId = state.me) {
      state.world = worldFromSnapshot(world);
      state.me = playerId;
      this.arena(state.world.bounds, state.world.obstacles);
    },
    arena(bounds, obstacles) {
      view.world.setBounds(bounds);
      view.world.setObstacles(obstacles);
      view.invalidate();
      hud.setArena(bounds, obstacles);
    },
    frame: (bytes, pose, arrival) => view.pushFrame(bytes, pose, arrival),
    /**
     * `/game`'s `pose {robot, pose: [x, y, yaw], pose_t, seen_t, source}`: the robot as tracked
     * now. The minimap follows the drawn video frame's pose; without video for a second, this one.
     * @param {import('../shared/wire.js').PoseMessage} message
     */
    pose(message) {
      const p = message?.pose;
      if (!Array.isArray(p) || !p.every(Number.isFinite)) return;
      if (performance.now() - lastVideo > VIDEO_STALE_MS) state.robot = { x: p[0], y: p[1], yaw: p[2] };
    },
    /** Where the HUD draws this robot (the minimap, the arrows to zombies off the view). */
    robot: () => ({ ...state.robot }),
    /**
     * A game snapshot: the server's (zombies and bullets as columns, `players`, `round`, `score`)
     * or the view's own rows ({zombies: [{id, kind, state, x, y, yaw}], bullets, pickups,
     * player: {lives, score, round, zombies_left}}).
     */
    game(snapshot) {
      const columns = snapshot.zombies && !Array.isArray(snapshot.zombies);
      const zombies = columns ? zombieRows(snapshot.zombies, state.world, zombieBuffer) : snapshot.zombies;
      const bullets = snapshot.bullets && !Array.isArray(snapshot.bullets)
        ? bulletRows(snapshot.bullets, bulletBuffer)
        : snapshot.bullets;
      view.setGame({ zombies, bullets, pickups: snapshot.pickups });
      if (zombies) state.zombies = zombies;
      if (snapshot.robots) state.robots = snapshot.robots;
      let figures = snapshot.player;
      if (!figures && snapshot.players) {
        const me = snapshot.players.find((p) => p.id === state.me) ?? snapshot.players[0];
        state.robots = snapshot.players
          .filter((p) => p !== me && p.pose)
          .map((p) => ({ x: p.pose[0], y: p.pose[1] }));
        state.rapid = me?.rapid_fire === true;
        const left = zombies ? zombies.filter((z) => z.state !== 'dead').length : 0;
        figures = { lives: me?.lives ?? 0, score: snapshot.score, round: snapshot.round, zombies_left: left };
      }
      if (figures) hud.setPlayer(figures);
    },
    /**
     * One game event as the server sends it (arena/game/events.py; `/game`'s `events` list).
     * @param {import('../shared/wire.js').GameEvent} e
     */
    event(e) {
      for (const action of eventActions(e, state.me)) {
        if (action.do === 'hit') {
          hud.hit(action.bearing);
          sounds.hit();
        } else if (action.do === 'sound') sounds[action.name]();
        else if (action.do === 'freeze') state.link = { ...state.link, frozen: action.words };
        else if (action.do === 'resume') state.link = { ...state.link, frozen: null };
      }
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
