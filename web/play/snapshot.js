// The game server's wire format (arena/game/snapshot.py) to what the view draws. Pure; the
// per-snapshot rows are written into reused objects (30 snapshots a second, no garbage).

const STATE_NAMES = { spawn: 'spawn', walk: 'walk', attack: 'attack', dying: 'dead' };

/**
 * The static world sent once on join: bounds, obstacles, kind and state names.
 * @param {Partial<import('../shared/wire.js').GameWorld>} world
 */
export function worldFromSnapshot(world) {
  const obstacles = (world.obstacles ?? []).map((o) => {
    const [x, y] = o.position;
    if (o.type === 'cylinder') return { shape: 'cylinder', x, y, radius: /** @type {number} */ (o.size) / 2, height: o.height };
    return { shape: 'box', x, y, size_x: o.size[0], size_y: o.size[1], height: o.height };
  });
  return {
    bounds: world.bounds,
    obstacles,
    kinds: (world.zombie_kinds ?? []).map((k) => k.name),
    states: (world.zombie_states ?? []).map((s) => STATE_NAMES[s] ?? s),
  };
}

function rows(out, n, make) {
  while (out.length < n) out.push(make());
  out.length = n;
  return out;
}

/** Zombie columns {id, kind, state, x, y, heading, phase} -> rows [{id, kind, state, x, y, yaw, phase}]. */
/**
 * @param {import('../shared/wire.js').ZombieColumns | undefined} cols
 * @param {{kinds: string[], states: string[]}} world
 * @param {{id: number, kind: string, state: string, x: number, y: number, yaw: number, phase: number}[]} [out]
 */
export function zombieRows(cols, world, out = []) {
  const n = cols?.id?.length ?? 0;
  rows(out, n, () => ({ id: 0, kind: '', state: '', x: 0, y: 0, yaw: 0, phase: 0 }));
  for (let i = 0; i < n; i += 1) {
    const row = out[i];
    row.id = cols.id[i];
    row.kind = world.kinds[cols.kind[i]] ?? 'walker';
    row.state = world.states[cols.state[i]] ?? 'walk';
    row.x = cols.x[i];
    row.y = cols.y[i];
    row.yaw = cols.heading[i];
    row.phase = cols.phase?.[i] ?? 0;
  }
  return out;
}

/** Bullet columns {id, x, y, heading} -> rows [{x, y}]. */
/**
 * @param {import('../shared/wire.js').BulletColumns | undefined} cols
 * @param {{x: number, y: number}[]} [out]
 */
export function bulletRows(cols, out = []) {
  const n = cols?.id?.length ?? 0;
  rows(out, n, () => ({ x: 0, y: 0 }));
  for (let i = 0; i < n; i += 1) {
    out[i].x = cols.x[i];
    out[i].y = cols.y[i];
  }
  return out;
}

// A camera without a calibration is drawn as a plain pinhole of about a phone camera's field of
// view (63° across, arena.sim.fpv.world's DEFAULT_INTRINSICS), centred, without lens distortion.
const ASSUMED_FX_PER_WIDTH = 520 / 640;

/** The pinhole assumed for a `width` x `height` stream that has no calibration. */
export function assumedIntrinsics(width, height) {
  const f = ASSUMED_FX_PER_WIDTH * width;
  return { fx: f, fy: f, cx: (width - 1) / 2, cy: (height - 1) / 2, width, height, dist: {} };
}

/**
 * The robot camera of `/game`'s `welcome.camera` or the relay's `camera_info` ({width, height,
 * intrinsics, reason, mount: {forward, right, height, pitch}} in arena.model.fpv's convention) as
 * PlayerView.setCamera's arguments plus `calibrated` and `reason`. Without intrinsics (a robot whose
 * camera has no calibration) the stream's size gives an assumed pinhole, so its video still fills
 * the view; null when there is not even a size.
 */
/** @param {Partial<import('../shared/wire.js').CameraInfo> | null | undefined} camera */
export function cameraFromWelcome(camera) {
  const { width, height } = camera ?? {};
  const sized = Number.isInteger(width) && Number.isInteger(height) && width > 0 && height > 0;
  if (!camera?.intrinsics && !sized) return null;
  const { forward = 0, right = 0, height: up = 0, pitch = 0 } = camera.mount ?? {};
  const calibrated = Boolean(camera.intrinsics);
  return {
    intrinsics: camera.intrinsics ?? assumedIntrinsics(width, height),
    offset: { forward, right, up, pitch },
    baseHeight: 0,
    calibrated,
    reason: calibrated ? '' : String(camera.reason || 'no calibration'),
  };
}

const FREEZE_WORDS = {
  link_down: "your robot's link is down",
  pose_stale: 'the camera cannot see your robot',
  no_input: 'no input from this browser',
};

/**
 * What the page does about one game event (arena/game/events.py) for player `me`: a list of
 * actions [{do: 'hit', bearing} | {do: 'sound', name} | {do: 'freeze', words} | {do: 'resume'}].
 */
export function eventActions(event, me) {
  switch (event.type) {
    case 'player_hit':
      return event.player === me ? [{ do: 'hit', bearing: event.direction }] : [];
    case 'shot':
      return event.player === me ? [] : [{ do: 'sound', name: 'shot' }]; // our own shot already played
    case 'zombie_killed':
      return [{ do: 'sound', name: 'kill' }];
    case 'pickup_taken':
      return event.player === me ? [{ do: 'sound', name: 'pickup' }] : [];
    case 'round_started':
      return [{ do: 'sound', name: 'round' }];
    case 'player_frozen':
      return event.player === me
        ? [{ do: 'freeze', words: FREEZE_WORDS[event.reason] ?? String(event.reason) }]
        : [];
    case 'player_resumed':
      return event.player === me ? [{ do: 'resume' }] : [];
    default:
      return [];
  }
}
