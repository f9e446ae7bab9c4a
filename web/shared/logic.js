// Pure logic of the home, register, kiosk and operator pages (node --test web/test/pages.test.js).

import { minimapTransform } from '../play/hud-logic.js';

export const NICKNAME_MAX = 24;

// What the server refuses in a nickname (arena/store/models.py): controls (Cc), line and paragraph
// separators (Zl, Zp) and the bidi embeddings, overrides and isolates.
const FORBIDDEN = /[\p{Cc}\p{Zl}\p{Zp}\u202A-\u202E\u2066-\u2069]/u;

/** The nickname as the server stores it (NFC, trimmed), or {error} saying why it is refused. */
export function checkNickname(raw) {
  const nickname = String(raw ?? '').normalize('NFC').trim();
  if (!nickname) return { error: 'Type a nickname (1 to 24 characters).' };
  const length = [...nickname].length;
  if (length > NICKNAME_MAX) return { error: `${length} characters is too long: at most ${NICKNAME_MAX}.` };
  const bad = nickname.match(FORBIDDEN);
  if (bad) {
    const code = bad[0].codePointAt(0).toString(16).toUpperCase().padStart(4, '0');
    return { error: `No control characters, please (U+${code}).` };
  }
  return { nickname };
}

const STATE_WORDS = {
  lobby: 'Waiting for players',
  countdown: 'Starting soon',
  running: 'Game running',
  over: 'Game over',
};

/** What the home page shows for `GET /api/game` (or null), `GET /api/player` and a Start refusal. */
export function homeView(game, me, refusal = '') {
  const seat = me?.seat ?? null;
  const state = game?.state ?? null;
  const view = {
    title: state ? STATE_WORDS[state] ?? state : 'No game yet',
    detail: '',
    start: { shown: !seat, enabled: false, label: 'Start' },
    message: '',
    seat,
    register: null,
  };
  if (game) {
    const n = game.players?.length ?? 0;
    view.detail = `Round ${game.round} · score ${game.score} · ${n} player${n === 1 ? '' : 's'}`
      + (state === 'running' ? ` · ${game.zombies} zombies` : '');
  }
  const last = me?.last_game;
  if (last && !last.registered) view.register = { score: last.score, href: '/register' };
  if (seat) {
    view.message = `Robot ${seat.robot} is yours.`;
    return view;
  }
  if (!game) {
    view.message = 'The game server is starting…';
  } else if (state === 'running' || state === 'countdown') {
    view.message = 'Game running, wait: you can start when it is over.';
  } else if (refusal) {
    // The server names the robots a mission or drawing run holds: "no robot free: … (r1 is in a
    // mission run)"; the player is told that part too.
    const why = /\(([^()]*)\)$/.exec(refusal)?.[1];
    view.message = refusal.startsWith('no robot free')
      ? `No robot free: try again in a moment${why ? ` (${why})` : ''}.`
      : refusal;
    view.start.enabled = true;
  } else {
    view.start.enabled = true;
  }
  return view;
}

/** The kiosk's screens: the 1- and 2-player boards side by side first (always), then the other
 * player counts that have scores, two at a time. */
export function kioskPages(boards) {
  const others = Object.keys(boards ?? {}).map(Number)
    .filter((n) => Number.isInteger(n) && n > 2).sort((a, b) => a - b);
  const pages = [[1, 2]];
  for (let i = 0; i < others.length; i += 2) pages.push(others.slice(i, i + 2));
  return pages;
}

/** What the kiosk says when no board has a score yet, from the statistics it has: never "no
 * scores" beside a count of games played. */
export function kioskEmptyText(stats) {
  const counted = Number(stats?.games_played ?? 0);
  const played = counted + Number(stats?.round_one_games ?? 0);
  if (!played) return 'No games yet. Play one!';
  const games = `${played} game${played === 1 ? '' : 's'} played`;
  return `${games}, none on the board yet: enter a nickname after your game.`;
}

/** The line under the statistics about the games they leave out (round-1-only ones). */
export function roundOneNote(stats) {
  const n = Number(stats?.round_one_games ?? 0);
  if (!n) return '';
  return `Not counted: ${n} game${n === 1 ? '' : 's'} that ended in round 1.`;
}

/** A number for a board cell: integers as they are, averages to one decimal, "–" for none. */
export function figure(value, digits = 0) {
  if (value === null || value === undefined || !Number.isFinite(Number(value))) return '–';
  return Number(value).toFixed(digits);
}

/** Seconds as "0.4 s" / "12 s" / "3 min" for an age. */
export function age(seconds) {
  if (!Number.isFinite(seconds)) return '–';
  if (seconds < 10) return `${seconds.toFixed(1)} s`;
  if (seconds < 120) return `${Math.round(seconds)} s`;
  return `${Math.round(seconds / 60)} min`;
}

/** A world -> canvas transform keeping the arena's aspect ratio (y up on screen): the player's
 * minimap fit, with the console's margin and x and y mapped separately. */
export function mapTransform(bounds, width, height, margin = 16) {
  const { scale, toMap } = minimapTransform(bounds, width, height, margin);
  return { scale, x: (x) => toMap(x, bounds.y_min)[0], y: (y) => toMap(bounds.x_min, y)[1] };
}

/**
 * The console's caption of a relayed video frame (arena/hub/relay.py's header {robot, seq, pose,
 * age_s}): its stamped pose, and its latency: capture to sent by the server (`age_s`) plus arrival
 * to drawn in this browser (`drawnMs`; the network between is not counted).
 */
export function videoCaption(header, drawnMs) {
  const p = header?.pose;
  const pose = p && [p.x, p.y, p.yaw].every(Number.isFinite)
    ? `x ${p.x.toFixed(3)} m · y ${p.y.toFixed(3)} m · yaw ${((p.yaw * 180) / Math.PI).toFixed(1)}°`
    : 'no pose (not tracked when taken)';
  const server = Number(header?.age_s);
  const latency = Number.isFinite(server) ? `latency ${Math.round(server * 1000 + drawnMs)} ms` : '';
  return [`frame ${header?.seq ?? '–'}`, pose, latency].filter(Boolean).join(' · ');
}

/** The relay's `video {robot, status, reason}` in words. */
export function videoStatusText({ robot = '', status = '', reason = '' } = {}) {
  if (status === 'streaming') return `${robot}'s camera: streaming`;
  if (status === 'connecting') return `Connecting to ${robot}'s camera…`;
  if (status === 'offline') return `${robot}'s camera is offline${reason ? ` (${reason})` : ''}: reconnecting…`;
  if (status === 'no camera') return `${robot} has no camera.`;
  if (status === 'stalled') return `${robot}'s camera is stalled: ${reason || 'no frames'}`;
  return `${robot}'s camera: ${status}`;
}

// A file size as people read it: 512 B, 3.4 kB, 12 MB, 1.5 GB.
export function byteSize(bytes) {
  const units = ['B', 'kB', 'MB', 'GB', 'TB'];
  let value = bytes;
  let unit = 0;
  while (value >= 1000 && unit < units.length - 1) {
    value /= 1000;
    unit += 1;
  }
  return unit === 0 ? `${value} B` : `${value < 10 ? value.toFixed(1) : Math.round(value)} ${units[unit]}`;
}
