// Zombie animation as pure functions of time: joint angles for walk, attack and death, and the
// client-side record of each zombie (smoothed position, gait phase, state clock). No three.js.

/** How each kind moves and looks (sizes in metres; `parts` scale the body boxes). */
export const KINDS = {
  walker: {
    height: 0.22,
    cadence: 1.6, // gait cycles per second at full pace
    legSwing: 0.45,
    armRaise: -1.35, // arms held forward (radians about the shoulder's y axis, -pi/2 = level)
    armSwing: 0.12,
    lean: 0.18,
    sway: 0.16, // the shamble: the torso rolls from side to side
    headLoll: 0.35,
    colors: { skin: 0x7fae5a, shirt: 0x4a5a78, pants: 0x3b3226, eyes: 0xfff35c },
    bulk: 1.0,
  },
  runner: {
    height: 0.24,
    cadence: 3.0,
    legSwing: 0.8,
    armRaise: -0.9,
    armSwing: 0.6,
    lean: 0.45,
    sway: 0.05,
    headLoll: 0.1,
    colors: { skin: 0xc4503e, shirt: 0x2a2a2a, pants: 0x5a1f1a, eyes: 0xff3b1f },
    bulk: 0.9,
  },
  brute: {
    height: 0.32,
    cadence: 1.1,
    legSwing: 0.35,
    armRaise: -1.2,
    armSwing: 0.2,
    lean: 0.1,
    sway: 0.1,
    headLoll: 0.15,
    colors: { skin: 0x8a7fa0, shirt: 0x5b2333, pants: 0x2b2b3a, eyes: 0x7cf4ff },
    bulk: 1.45,
  },
};

export const RISE_S = 0.6; // a spawning zombie climbs out of the floor in this time
export const FALL_S = 0.55; // a dead zombie falls over in this time...
export const SINK_AFTER_S = 1.4; // ...lies still, then sinks into the floor
export const GONE_AFTER_S = 2.4; // and is removed

/** The visual kind for a server kind name (unknown kinds look like walkers). */
export function kindOf(name) {
  return Object.hasOwn(KINDS, name) ? name : 'walker';
}

/** A fresh joint-angle object, filled by `jointAngles` (allocate once per zombie). */
export function newJoints() {
  return {
    hipL: 0,
    hipR: 0,
    armL: 0,
    armR: 0,
    pitch: 0,
    roll: 0,
    headYaw: 0,
    headPitch: 0,
    bob: 0,
    fall: 0,
    sink: 0,
  };
}

/**
 * Joint angles of a zombie of `kind` in `state` ('spawn', 'walk', 'attack', 'dead'; anything else
 * idles)
 * at gait `phase` (cycles) and `since` seconds in that state, written into `out`.
 */
export function jointAngles(kind, state, phase, since, out) {
  const k = KINDS[kind] ?? KINDS.walker;
  const w = 2 * Math.PI * phase;
  const s = Math.sin(w);
  out.fall = 0;
  out.sink = 0;
  out.headYaw = k.headLoll * 0.4 * Math.sin(w * 0.5);
  if (state === 'attack') {
    // Both arms chop down and back up twice a second; the body lunges into each swing.
    const chop = 0.5 - 0.5 * Math.cos(2 * Math.PI * 2 * since);
    out.armL = k.armRaise - 0.9 + 1.6 * chop;
    out.armR = k.armRaise - 0.9 + 1.6 * (1 - chop);
    out.hipL = 0.25;
    out.hipR = -0.15;
    out.pitch = k.lean + 0.35 * chop;
    out.roll = 0;
    out.headPitch = 0.2 * chop;
    out.bob = 0;
    return out;
  }
  if (state === 'spawn') {
    // Climbing out of the floor, arms up and clawing.
    const t = Math.min(since / RISE_S, 1);
    out.armL = -2.6 + 0.4 * Math.sin(w * 3);
    out.armR = -2.6 - 0.4 * Math.sin(w * 3);
    out.hipL = out.hipR = 0;
    out.pitch = 0.2 * (1 - t);
    out.roll = 0;
    out.headPitch = -0.3;
    out.bob = 0;
    out.sink = 1 - t;
    return out;
  }
  const moving = state === 'walk' ? 1 : 0.15;
  out.hipL = k.legSwing * moving * s;
  out.hipR = -k.legSwing * moving * s;
  out.armL = k.armRaise + k.armSwing * moving * -s;
  out.armR = k.armRaise + k.armSwing * moving * s;
  out.pitch = k.lean * moving;
  out.roll = k.sway * moving * Math.sin(w + Math.PI / 2);
  out.headPitch = k.headLoll * (0.5 + 0.5 * Math.sin(w * 0.5)) * moving;
  out.bob = 0.03 * moving * Math.abs(Math.cos(w)); // up at mid-stride
  if (state === 'dead') {
    const t = Math.min(since / FALL_S, 1);
    out.fall = -(Math.PI / 2) * t * t; // backwards, accelerating like a falling plank
    out.armL = out.armR = k.armRaise * (1 - t) - 0.25 * t; // arms drop along the body
    out.hipL = out.hipR = 0.1 * t;
    out.pitch = 0;
    out.roll = 0;
    out.bob = 0;
    out.sink = since > SINK_AFTER_S ? Math.min((since - SINK_AFTER_S) / 0.8, 1) : 0;
  }
  return out;
}

/** The client's view of one zombie: smoothed pose, gait phase and state clock. */
export function newRecord() {
  return {
    id: null,
    kind: 'walker',
    state: 'walk',
    since: 0, // seconds in the current state
    x: 0,
    y: 0,
    yaw: 0,
    tx: 0, // target pose from the latest snapshot
    ty: 0,
    tyaw: 0,
    phase: 0,
    seen: 0, // generation of the last snapshot that listed it
    range: 0, // squared distance to the camera, for drawing nearest first
    joints: newJoints(),
  };
}

/** Shortest signed angle from a to b. */
export function angleDelta(a, b) {
  let d = (b - a) % (2 * Math.PI);
  if (d > Math.PI) d -= 2 * Math.PI;
  if (d < -Math.PI) d += 2 * Math.PI;
  return d;
}

/**
 * Advance a record by dt seconds: ease toward the snapshot pose (about 50 ms), advance the gait
 * phase with the distance walked, count time in state, and fill its joint angles.
 */
export function advance(rec, dt) {
  const k = KINDS[rec.kind];
  const ease = 1 - Math.exp(-dt / 0.05);
  const dx = (rec.tx - rec.x) * ease;
  const dy = (rec.ty - rec.y) * ease;
  rec.x += dx;
  rec.y += dy;
  rec.yaw += angleDelta(rec.yaw, rec.tyaw) * ease;
  rec.since += dt;
  if (rec.state !== 'dead') {
    // Phase from the distance walked, with a floor so a zombie pushing against a robot still moves.
    const stride = k.height * 1.1;
    rec.phase = (rec.phase + Math.max(Math.hypot(dx, dy) / stride, k.cadence * 0.25 * dt)) % 1;
  }
  jointAngles(rec.kind, rec.state, rec.phase, rec.since, rec.joints);
  return rec;
}
