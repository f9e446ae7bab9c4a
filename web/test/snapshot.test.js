import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  bulletRows,
  cameraFromWelcome,
  eventActions,
  worldFromSnapshot,
  zombieRows,
} from '../play/snapshot.js';

// As arena/game/snapshot.py's world_snapshot and snapshot send them.
/** @type {Partial<import('../shared/wire.js').GameWorld>} */
const WORLD = {
  bounds: { x_min: -1, y_min: -0.75, x_max: 1, y_max: 0.75 },
  obstacles: [
    { type: 'box', position: [0.3, 0.2], size: [0.2, 0.1], height: 0.3 },
    { type: 'cylinder', position: [-0.4, 0.1], size: 0.16, height: 0.25 },
  ],
  zombie_kinds: [
    { name: 'walker', radius: 0.05, speed: 0.1, hp: 2 },
    { name: 'runner', radius: 0.045, speed: 0.22, hp: 1 },
    { name: 'brute', radius: 0.07, speed: 0.07, hp: 6 },
  ],
  zombie_states: ['spawn', 'walk', 'attack', 'dying'],
};

test('the static world: obstacles in the view shape, dying drawn as dead', () => {
  const world = worldFromSnapshot(WORLD);
  assert.deepEqual(world.obstacles, [
    { shape: 'box', x: 0.3, y: 0.2, size_x: 0.2, size_y: 0.1, height: 0.3 },
    { shape: 'cylinder', x: -0.4, y: 0.1, radius: 0.08, height: 0.25 },
  ]);
  assert.deepEqual(world.kinds, ['walker', 'runner', 'brute']);
  assert.deepEqual(world.states, ['spawn', 'walk', 'attack', 'dead']);
});

test('zombie and bullet columns become rows, reusing the same objects', () => {
  const world = worldFromSnapshot(WORLD);
  const cols = {
    id: [4, 9],
    kind: [2, 0],
    state: [3, 1],
    x: [0.5, -0.2],
    y: [0.1, 0.3],
    heading: [1.5, -3.0],
    phase: [0.25, 0.5],
    hp: [3, 1],
  };
  const out = zombieRows(cols, world);
  assert.deepEqual(out[0], { id: 4, kind: 'brute', state: 'dead', x: 0.5, y: 0.1, yaw: 1.5, phase: 0.25 });
  assert.equal(out[1].kind, 'walker');
  const first = out[0];
  const again = zombieRows({ ...cols, id: [7], kind: [1], state: [0] }, world, out);
  assert.equal(again, out);
  assert.equal(again.length, 1);
  assert.equal(again[0], first); // the same object, refilled
  assert.equal(again[0].state, 'spawn');
  assert.deepEqual(zombieRows(undefined, world), []);
  const bullets = bulletRows({ id: [1, 2], x: [0, 1], y: [2, 3], heading: [0, 0] });
  assert.deepEqual(bullets, [
    { x: 0, y: 2 },
    { x: 1, y: 3 },
  ]);
});

test("welcome's camera: the mount's absolute height becomes the offset's up from 0", () => {
  const intrinsics = { fx: 500, fy: 500, cx: 320, cy: 240, width: 640, height: 480, dist: {} };
  const camera = { intrinsics, mount: { forward: 0.075, right: -0.05, height: 0.045, pitch: 0.1 } };
  assert.deepEqual(cameraFromWelcome(camera), {
    intrinsics,
    offset: { forward: 0.075, right: -0.05, up: 0.045, pitch: 0.1 },
    baseHeight: 0,
    calibrated: true,
    reason: '',
  });
  assert.equal(cameraFromWelcome({ intrinsics: null }), null);
  // No calibration: the stream's size gives a centred pinhole, and the page says why.
  const plain = cameraFromWelcome({ ...camera, intrinsics: null, width: 640, height: 480, reason: 'robot r1 has no camera_calibration' });
  assert.deepEqual(plain.intrinsics, { fx: 520, fy: 520, cx: 319.5, cy: 239.5, width: 640, height: 480, dist: {} });
  assert.equal(plain.calibrated, false);
  assert.equal(plain.reason, 'robot r1 has no camera_calibration');
  assert.equal(cameraFromWelcome({ intrinsics: null, width: 0, height: 480 }), null);
});

test('game events: own hits flash with their direction, freezes in words, others ignored', () => {
  assert.deepEqual(eventActions({ type: 'player_hit', player: 'p-1', direction: 2 }, 'p-1'), [
    { do: 'hit', bearing: 2 },
  ]);
  assert.deepEqual(eventActions({ type: 'player_hit', player: 'p-2', direction: 2 }, 'p-1'), []);
  assert.deepEqual(eventActions({ type: 'player_frozen', player: 'p-1', reason: 'pose_stale' }, 'p-1'), [
    { do: 'freeze', words: 'the camera cannot see your robot' },
  ]);
  assert.deepEqual(eventActions({ type: 'zombie_killed', player: 'p-2' }, 'p-1'), [
    { do: 'sound', name: 'kill' },
  ]);
  assert.deepEqual(eventActions({ type: 'jolt' }, 'p-1'), []);
});
