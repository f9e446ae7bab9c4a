import assert from 'node:assert/strict';
import { test } from 'node:test';

import { Zombies } from '../play/zombies.js';

const BOXES = 8; // body parts per zombie
const CORNERS = 24; // vertices per box

/** The vertices [x, y, z] of the zombie in draw slot `slot`. */
function slotVertices(zombies, slot) {
  const p = zombies.positions.array;
  const out = [];
  for (let v = slot * BOXES * CORNERS; v < (slot + 1) * BOXES * CORNERS; v += 1) {
    out.push([p[3 * v], p[3 * v + 1], p[3 * v + 2]]);
  }
  return out;
}

const centre = (vs) => [0, 1, 2].map((k) => vs.reduce((sum, v) => sum + v[k], 0) / vs.length);

test('any number of zombies is one mesh drawn in one call over exactly their boxes', () => {
  const zombies = new Zombies(64);
  assert.equal(zombies.group.children.length, 1);
  const kinds = ['walker', 'runner', 'brute'];
  const list = Array.from({ length: 50 }, (_, i) => ({ id: i, kind: kinds[i % 3], x: i * 0.1, y: 0, yaw: 0, state: 'walk' }));
  zombies.update(list);
  zombies.animate(0.016);
  assert.equal(zombies.count, 50);
  assert.equal(zombies.geometry.drawRange.count, 50 * BOXES * 36);
  zombies.update(list.slice(0, 3));
  zombies.animate(3.0); // the 47 that left the snapshot fall, sink and are gone
  zombies.animate(0.016);
  assert.equal(zombies.count, 3);
  assert.equal(zombies.geometry.drawRange.count, 3 * BOXES * 36);
});

test('the nearest zombie is drawn first, and each slot wears its zombie kind colours', () => {
  const zombies = new Zombies();
  zombies.update([
    { id: 1, kind: 'walker', x: 2.0, y: 0, yaw: 0, state: 'walk' },
    { id: 2, kind: 'runner', x: 0.5, y: 0.1, yaw: 0, state: 'walk' },
    { id: 3, kind: 'brute', x: 1.2, y: -0.1, yaw: 0, state: 'walk' },
  ]);
  zombies.animate(0.016, [0, 0, 0.1]);
  const xs = [0, 1, 2].map((slot) => centre(slotVertices(zombies, slot))[0]);
  assert.ok(Math.abs(xs[0] - 0.5) < 0.1 && Math.abs(xs[1] - 1.2) < 0.1 && Math.abs(xs[2] - 2.0) < 0.1, `${xs}`);
  const firstColour = (slot) => {
    const at = slot * BOXES * CORNERS * 3;
    return Array.from(zombies.colors.array.subarray(at, at + 3));
  };
  assert.deepEqual(firstColour(0), Array.from(zombies.kindColors.runner.subarray(0, 3)));
  // The camera moves behind the walker: the order and the colours follow.
  zombies.animate(0.016, [3, 0, 0.1]);
  assert.ok(Math.abs(centre(slotVertices(zombies, 0))[0] - 2.0) < 0.1);
  assert.deepEqual(firstColour(0), Array.from(zombies.kindColors.walker.subarray(0, 3)));
  assert.notDeepEqual(zombies.kindColors.walker.subarray(0, 3), zombies.kindColors.runner.subarray(0, 3));
});

test('nothing is drawn below the floor: a rising zombie is cut off at z = 0, a walker stands on it', () => {
  const zombies = new Zombies();
  zombies.update([{ id: 1, kind: 'walker', x: 0, y: 0, yaw: 0, state: 'spawn' }]);
  zombies.animate(0.1); // a sixth of the way out of the floor
  const rising = slotVertices(zombies, 0).map((v) => v[2]);
  assert.ok(Math.min(...rising) === 0, `${Math.min(...rising)}`);
  assert.ok(rising.filter((z) => z === 0).length > CORNERS, 'the part under the floor is flattened onto it');
  const top = Math.max(...rising);
  zombies.update([{ id: 1, kind: 'walker', x: 0, y: 0, yaw: 0, state: 'walk' }]);
  zombies.animate(0.5);
  const walking = slotVertices(zombies, 0).map((v) => v[2]);
  assert.ok(Math.min(...walking) >= 0 && Math.min(...walking) < 0.01, `${Math.min(...walking)}`);
  assert.ok(Math.max(...walking) > top + 0.05, 'risen: taller than while climbing out');
});
