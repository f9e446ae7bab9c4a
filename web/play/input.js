// Pure input mapping of the player page: keys, a gamepad and a touch joystick to drive axes, and
// axes to wheel speeds. No DOM; tested with `node --test web/test/`.

/** Drive axes {forward, turn} in [-1, 1]; turn > 0 turns left (counter-clockwise). */
export const IDLE = Object.freeze({ forward: 0, turn: 0 });

const FORWARD_KEYS = new Set(['KeyW', 'ArrowUp']);
const BACK_KEYS = new Set(['KeyS', 'ArrowDown']);
const LEFT_KEYS = new Set(['KeyA', 'ArrowLeft']);
const RIGHT_KEYS = new Set(['KeyD', 'ArrowRight']);
export const DRIVE_KEYS = new Set([...FORWARD_KEYS, ...BACK_KEYS, ...LEFT_KEYS, ...RIGHT_KEYS]);
export const FIRE_KEYS = new Set(['Space']);

function any(pressed, keys) {
  for (const key of keys) if (pressed.has(key)) return true;
  return false;
}

/** Axes from the set of pressed `KeyboardEvent.code`s (WASD and the arrow keys). */
export function axesFromKeys(pressed) {
  const forward = (any(pressed, FORWARD_KEYS) ? 1 : 0) - (any(pressed, BACK_KEYS) ? 1 : 0);
  const turn = (any(pressed, LEFT_KEYS) ? 1 : 0) - (any(pressed, RIGHT_KEYS) ? 1 : 0);
  // Turning while driving at full speed would saturate one wheel: soften the turn.
  return { forward, turn: forward !== 0 ? turn * 0.6 : turn };
}

/** Scale a stick's (x, y) with a radial dead zone: 0 inside it, rising to 1 at the rim. */
export function deadZone(x, y, zone = 0.15) {
  const r = Math.hypot(x, y);
  if (r <= zone) return [0, 0];
  const scaled = Math.min((r - zone) / (1 - zone), 1) / r;
  return [x * scaled, y * scaled];
}

/**
 * Axes and fire from a standard-mapping Gamepad (axes[0], axes[1]: left stick, up negative;
 * buttons 0 (A) and 7 (right trigger) fire; the d-pad drives too).
 */
export function readGamepad(pad, zone = 0.15) {
  if (!pad || !pad.connected) return { forward: 0, turn: 0, fire: false };
  const [x, y] = deadZone(pad.axes[0] ?? 0, pad.axes[1] ?? 0, zone);
  const button = (i) => pad.buttons[i]?.pressed === true || (pad.buttons[i]?.value ?? 0) > 0.5;
  let forward = -y;
  let turn = -x;
  if (button(12)) forward = 1;
  if (button(13)) forward = -1;
  if (button(14)) turn = 1;
  if (button(15)) turn = -1;
  return { forward, turn, fire: button(0) || button(7) };
}

/** Axes from a touch joystick displaced by (dx, dy) CSS px from its centre, of `radius` px. */
export function axesFromJoystick(dx, dy, radius) {
  const r = Math.hypot(dx, dy);
  const k = r > radius ? radius / r : 1;
  return { forward: (-dy * k) / radius, turn: (-dx * k) / radius };
}

/**
 * Wheel speeds {left, right} (rad/s) for axes, with the wheel limit `maxWheel`: differential
 * mixing (left = forward - turn, right = forward + turn), scaled down together when one would
 * exceed the limit so that the curve's shape is kept.
 */
export function wheelSpeeds({ forward, turn }, maxWheel) {
  let left = forward - turn;
  let right = forward + turn;
  const peak = Math.max(Math.abs(left), Math.abs(right), 1);
  left /= peak;
  right /= peak;
  return { left: left * maxWheel + 0, right: right * maxWheel + 0 }; // + 0: no -0 on the wire
}

/** The strongest of several axes sources (keys, gamepad, joystick): the largest magnitude wins. */
export function combineAxes(...sources) {
  let best = IDLE;
  let size = 0;
  for (const s of sources) {
    const m = Math.hypot(s.forward, s.turn);
    if (m > size) {
      best = s;
      size = m;
    }
  }
  return { forward: best.forward, turn: best.turn };
}
