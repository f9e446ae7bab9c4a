import { test } from 'node:test';
import assert from 'node:assert/strict';
import { clock, poseBounds } from '../replay/logic.js';

test('clock shows minutes and seconds, never negative', () => {
  assert.equal(clock(0), '0:00');
  assert.equal(clock(61.9), '1:01');
  assert.equal(clock(-3), '0:00');
});

test('the map grows to hold every robot with a margin', () => {
  assert.deepEqual(poseBounds([]), { x_min: -1, y_min: -0.6, x_max: 1, y_max: 0.6 });
  const b = poseBounds([{ x: 1.5, y: -0.1 }, { x: -0.2, y: 0.9 }]);
  assert.deepEqual(b, { x_min: -1, y_min: -0.6, x_max: 1.7, y_max: 1.1 });
});
