import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  axesFromJoystick,
  axesFromKeys,
  combineAxes,
  deadZone,
  readGamepad,
  wheelSpeeds,
} from '../play/input.js';

test('keys: WASD and arrows drive and turn; opposite keys cancel', () => {
  assert.deepEqual(axesFromKeys(new Set()), { forward: 0, turn: 0 });
  assert.deepEqual(axesFromKeys(new Set(['KeyW'])), { forward: 1, turn: 0 });
  assert.deepEqual(axesFromKeys(new Set(['ArrowDown'])), { forward: -1, turn: 0 });
  assert.deepEqual(axesFromKeys(new Set(['KeyA'])), { forward: 0, turn: 1 });
  assert.deepEqual(axesFromKeys(new Set(['ArrowRight'])), { forward: 0, turn: -1 });
  assert.deepEqual(axesFromKeys(new Set(['KeyW', 'KeyS', 'KeyA', 'ArrowRight'])), {
    forward: 0,
    turn: 0,
  });
  const curve = axesFromKeys(new Set(['KeyW', 'KeyD']));
  assert.equal(curve.forward, 1);
  assert.ok(curve.turn < 0 && curve.turn > -1);
});

test('wheel speeds: differential mixing within the wheel limit', () => {
  assert.deepEqual(wheelSpeeds({ forward: 1, turn: 0 }, 10), { left: 10, right: 10 });
  assert.deepEqual(wheelSpeeds({ forward: 0, turn: 1 }, 10), { left: -10, right: 10 });
  assert.deepEqual(wheelSpeeds({ forward: 0, turn: 0 }, 10), { left: 0, right: 0 });
  assert.ok(!Object.is(wheelSpeeds({ forward: 0, turn: 0 }, 10).left, -0));
  // Full speed and a turn: the outer wheel at the limit, the ratio kept.
  const { left, right } = wheelSpeeds({ forward: 1, turn: -0.5 }, 8);
  assert.equal(left, 8);
  assert.ok(Math.abs(right - 8 / 3) < 1e-12, `${right}`);
  const back = wheelSpeeds({ forward: -0.5, turn: 0 }, 8);
  assert.deepEqual(back, { left: -4, right: -4 });
});

test('gamepad: dead zone, stick up drives forward, A or the trigger fires, missing pad idles', () => {
  assert.deepEqual(deadZone(0.1, -0.1), [0, 0]);
  const [x, y] = deadZone(0, -1);
  assert.equal(x, 0);
  assert.equal(y, -1);
  const pad = (axes, pressed = []) => ({
    connected: true,
    axes,
    buttons: Array.from({ length: 16 }, (_, i) => ({ pressed: pressed.includes(i), value: 0 })),
  });
  const stick = readGamepad(pad([0, -1]));
  assert.equal(stick.forward, 1);
  assert.equal(stick.fire, false);
  assert.equal(readGamepad(pad([1, 0])).turn, -1);
  assert.equal(readGamepad(pad([0.05, 0.05], [7])).fire, true);
  assert.equal(readGamepad(pad([0, 0], [14])).turn, 1);
  assert.deepEqual(readGamepad(null), { forward: 0, turn: 0, fire: false });
  assert.deepEqual(readGamepad({ ...pad([0, -1]), connected: false }).forward, 0);
});

test('joystick: displacement over the radius, clamped at the rim', () => {
  assert.deepEqual(axesFromJoystick(0, -30, 60), { forward: 0.5, turn: -0 });
  const rim = axesFromJoystick(-300, 0, 60);
  assert.equal(rim.turn, 1);
  const diag = axesFromJoystick(100, 100, 50);
  assert.ok(Math.abs(Math.hypot(diag.forward, diag.turn) - 1) < 1e-12);
});

test('combined sources: the strongest input wins', () => {
  const keys = { forward: 0, turn: 0 };
  const pad = { forward: 0.4, turn: 0.1 };
  const stick = { forward: 0.9, turn: 0 };
  assert.deepEqual(combineAxes(keys, pad, stick), stick);
  assert.deepEqual(combineAxes(keys), { forward: 0, turn: 0 });
});
