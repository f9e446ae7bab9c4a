// The operator console: `/operator` (game snapshots, seats, links, actions, a robot's video) and
// `/state` (live poses, camera statistics, links). Returns its close function (sockets and timers stopped).
import { io } from 'socket.io-client';

import { $, el } from '../shared/common.js';
import { age, figure } from '../shared/logic.js';
import { openBoards } from './console-boards.js';
import { placementText, refreshCameraTiles, renderCameraTiles } from './console-cameras.js';
import { drawMap } from './console-map.js';
import { openMissions } from './console-missions.js';
import { openRecordings } from './console-recordings.js';
import { openFloorMap } from './console-floor-map.js';
import { openVideo } from './console-video.js';
import { worldFromSnapshot } from '../play/snapshot.js';

const PREVIEW_MS = 500;

export function openConsole(root, { onRefused }) {
  const live = { poses: new Map(), camera_stats: new Map(), link_state: new Map() };
  const keyOf = { poses: 'robot', camera_stats: 'camera', link_state: 'robot' };
  const game = { snapshot: null, summary: null, seats: [], world: null };
  const timers = [];
  let frame = 0;
  let closed = false; // late answers and pictures after sign-out touch nothing

  // Pose times are the server's monotonic clock (the game snapshot's t is game time, which starts
  // at 0): the server's now is read off the newest pose received, plus the time since it came.
  const clock = { t: null, at: 0 };
  const serverNow = () => (clock.t === null ? null : clock.t + (performance.now() - clock.at) / 1000);

  /**
   * @param {import('../shared/wire.js').StateUpdate} update
   * @param {boolean} replace
   */
  function mergeLive(update, replace) {
    for (const [topic, map] of Object.entries(live)) {
      if (replace) map.clear();
      for (const value of update?.[topic] ?? []) map.set(value[keyOf[topic]], value);
    }
    for (const pose of update?.poses ?? []) {
      if (Number.isFinite(pose.t) && (clock.t === null || pose.t > serverNow())) {
        clock.t = pose.t;
        clock.at = performance.now();
      }
    }
    renderTables();
  }

  /** @param {import('../shared/wire.js').OperatorGame} message */
  function onGame(message) {
    if (message.snapshot) game.snapshot = message.snapshot;
    if (message.summary) game.summary = message.summary;
    if (message.seats) game.seats = message.seats;
    if (message.world) game.world = worldFromSnapshot(message.world);
    renderGame();
  }

  // ----- rendering ---------------------------------------------------------------------------
  const row = (cells) => el('tr', '', {}, cells.map((c) => (c instanceof Node ? el('td', '', {}, [c]) : el('td', c))));

  let playersShown = '';
  const clockTime = (unixSeconds) => new Date(unixSeconds * 1000).toLocaleTimeString([], { hour12: false });

  function renderGame() {
    const s = game.summary;
    const words = s ? `${s.state} · round ${s.round} · score ${s.score} · ${s.zombies} zombies` : 'no game';
    $('game-state').textContent = words;
    $('game-state').dataset.state = s?.state ?? 'none';
    $('summary').textContent = game.snapshot?.countdown_s != null ? `countdown ${game.snapshot.countdown_s.toFixed(0)} s` : '';
    // Who holds the seat: the browser's address, since when, and whether it said ready.
    const holder = (seat) => (seat
      ? [seat.connected ? 'connected' : 'away', seat.address, `${clockTime(seat.since)} · ${seat.ready ? 'ready' : 'not ready'}`]
      : ['–', '–', '–']);
    const players = (game.snapshot?.players ?? []).map((p) => {
      const seat = game.seats.find((x) => x.player === p.id);
      const state = p.out ? `out (${p.out})` : p.frozen ? `frozen (${p.frozen})` : p.alive ? (p.ready ? 'ready' : 'playing') : 'dead';
      return row([p.id, p.robot, ...holder(seat), String(p.lives),
        String(p.kills), String(p.score), state, button('Kick', () => act('kick', { player: p.id }), `kick-${p.robot}`)]);
    });
    for (const seat of game.seats) {
      if (!(game.snapshot?.players ?? []).some((p) => p.id === seat.player)) {
        players.push(row([seat.player, seat.robot, ...holder(seat), '–', '–', '–', 'seated',
          button('Kick', () => act('kick', { player: seat.player }), `kick-${seat.robot}`)]));
      }
    }
    // Only a change redraws the table (it comes 30 times a second): a Kick button stays put.
    const shown = players.map((tr) => tr.textContent).join('\n');
    if (shown !== playersShown) {
      playersShown = shown;
      $('players').querySelector('tbody').replaceChildren(...players);
    }
  }

  // "camera: sees x -1.36..1.35, y -0.62..0.90 m" once the camera frame has found the floor.
  function worldFrame(s) {
    const frame = (s.frame ?? '').replace('_', ' ');
    if (!s.footprint_m) return frame || '–';
    const [x0, y0, x1, y1] = s.footprint_m.map((v) => v.toFixed(2));
    return `${frame}: sees x ${x0}…${x1}, y ${y0}…${y1} m`;
  }

  // The markers that placed the camera; a marker left out (moved since the map) is flagged.
  function placementCell(placement, frame) {
    const cell = el('span', placementText(placement, frame), { class: 'placement' });
    if (placement?.left_out.length) cell.dataset.leftOut = placement.left_out.join(' ');
    return cell;
  }

  function renderTables() {
    const cameras = [...live.camera_stats.values()].map((s) => row([
      s.camera, s.detail ? `${s.status}: ${s.detail}` : s.status, figure(s.fps, 1), `${figure(s.latency_ms)} ms`,
      String(s.dropped_frames + (s.bad_frames ?? 0)), String(s.markers_seen), worldFrame(s),
      placementCell(s.placement, s.frame),
    ]));
    $('cameras').querySelector('tbody').replaceChildren(...cameras);
    renderCameraTiles($('camera-tiles'), [...live.camera_stats.values()], pickPreview);
    for (const select of /** @type {HTMLSelectElement[]} */ ([$('refresh-camera'), $('preview-camera')])) {
      for (const name of live.camera_stats.keys()) {
        if (![...select.options].some((o) => o.value === name)) select.append(el('option', name, { value: name }));
      }
    }
    const now = serverNow();
    const names = new Set([...live.poses.keys(), ...live.link_state.keys()]);
    const robots = [...names].sort().map((name) => {
      const pose = live.poses.get(name);
      const link = live.link_state.get(name);
      const seat = game.seats.find((s) => s.robot === name);
      return row([
        name,
        pose ? pose.pose.x.toFixed(3) : '–',
        pose ? pose.pose.y.toFixed(3) : '–',
        pose ? ((pose.pose.yaw * 180) / Math.PI).toFixed(1) : '–',
        pose ? (pose.stale ? `${pose.source} (stale)` : pose.source) : '–',
        pose && now !== null ? age(Math.max(0, now - pose.t)) : '–',
        link ? (link.connected ? 'connected' : 'offline') : '–',
        link?.rtt_ms != null ? `${link.rtt_ms.toFixed(0)} ms` : '–',
        link?.battery != null ? `${link.battery.toFixed(2)} V` : '–',
        seat ? seat.player : '–',
      ]);
    });
    $('robots').querySelector('tbody').replaceChildren(...robots);
    $('live-empty').hidden = cameras.length + robots.length > 0;
  }

  function button(text, onClick, id, disabled = false) {
    const b = el('button', text, { type: 'button', 'data-id': id });
    b.disabled = disabled;
    b.addEventListener('click', onClick);
    return b;
  }

  function paint() {
    drawMap($('map'), {
      world: game.world, snapshot: game.snapshot, poses: live.poses, now: serverNow(), cameras: [...live.camera_stats.values()],
    });
    frame = requestAnimationFrame(paint);
  }

  // ----- the overhead camera, markers drawn by the server ---------------------------------------
  function refreshPreview() {
    const name = /** @type {HTMLSelectElement} */ ($('preview-camera')).value;
    if (!name) return;
    const img = /** @type {HTMLImageElement} */ ($('preview'));
    const next = new Image();
    next.onload = () => {
      if (closed) return;
      img.src = next.src; $('preview-status').textContent = '';
    };
    next.onerror = () => { if (!closed) $('preview-status').textContent = 'no picture yet'; };
    next.src = `/api/operator/cameras/${encodeURIComponent(name)}/preview.jpg?t=${Date.now()}`;
  }

  function pickPreview(name) {
    /** @type {HTMLSelectElement} */ ($('preview-camera')).value = name;
    refreshPreview();
  }

  // ----- actions -----------------------------------------------------------------------------
  const operator = io('/operator', { transports: ['websocket'] });
  const state = io('/state', { transports: ['websocket'] });

  function act(action, data) {
    const said = $('action-result');
    said.textContent = `${action}…`;
    const answer = (reply) => {
      if (closed) return;
      said.textContent = reply?.ok ? `${action}: done${reply.stopped != null ? ` (${reply.stopped} robots stopped)` : ''}`
        : `${action} refused: ${reply?.error ?? 'no answer'}`;
      said.dataset.ok = String(Boolean(reply?.ok));
    };
    if (data === undefined) operator.emit(action, answer);
    else operator.emit(action, data, answer);
  }

  const on = (id, event, handler) => $(id).addEventListener(event, (e) => { e.preventDefault(); handler(); });
  on('act-start', 'click', () => act('start'));
  on('act-stop', 'click', () => act('stop'));
  on('act-reset', 'click', () => act('reset'));
  on('act-emergency', 'click', () => act('emergency_stop'));
  on('act-resume', 'click', () => act('resume'));
  on('countdown-form', 'submit', () => act('countdown', { seconds: Number(/** @type {HTMLInputElement} */ ($('countdown')).value) }));
  on('countdown-wait', 'click', () => act('countdown', { seconds: null }));
  on('difficulty-form', 'submit', () => act('difficulty', { level: /** @type {HTMLSelectElement} */ ($('difficulty')).value }));
  on('refresh-form', 'submit', () => {
    const camera = /** @type {HTMLSelectElement} */ ($('refresh-camera')).value;
    act('refresh_world', camera ? { camera } : undefined);
  });

  operator.on('connect', () => { $('socket-status').textContent = 'connected'; });
  operator.on('disconnect', () => { $('socket-status').textContent = 'disconnected'; });
  operator.on('connect_error', (err) => {
    $('socket-status').textContent = `refused: ${err.message}`;
    onRefused?.();
  });
  const video = openVideo(operator);
  operator.on('snapshot', (/** @type {import('../shared/wire.js').OperatorGame} */ snapshot) => {
    video.robots(Object.keys(snapshot.robot_cameras ?? {}));
    onGame(snapshot);
    mergeLive({ poses: snapshot.poses, camera_stats: snapshot.cameras, link_state: snapshot.links }, true);
  });
  operator.on('game', onGame);
  operator.on('world', (world) => onGame({ world }));
  operator.on('links', (links) => mergeLive({ link_state: Array.isArray(links) ? links : [] }, false));
  state.on('snapshot', (snapshot) => mergeLive(snapshot, true));
  state.on('diff', (diff) => mergeLive(diff, false));

  $('preview-camera').addEventListener('change', refreshPreview);
  timers.push(setInterval(refreshPreview, PREVIEW_MS), setInterval(renderTables, 1000),
    setInterval(() => refreshCameraTiles($('camera-tiles'), () => closed), 1000));
  frame = requestAnimationFrame(paint);
  window.arenaConsole = { act, live, game };
  const closeMissions = openMissions();
  const closeRecordings = openRecordings();
  const closeFloorMap = openFloorMap();
  const closeBoards = openBoards();

  return () => {
    closed = true;
    video.close();
    closeMissions();
    closeRecordings();
    closeFloorMap();
    closeBoards();
    operator.off();
    state.off();
    operator.disconnect();
    state.disconnect();
    timers.forEach(clearInterval);
    cancelAnimationFrame(frame);
    delete window.arenaConsole;
  };
}
