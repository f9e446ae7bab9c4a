import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  FALL_S,
  KINDS,
  SINK_AFTER_S,
  advance,
  angleDelta,
  jointAngles,
  kindOf,
  newJoints,
  newRecord,
} from '../play/zombie-anim.js';

test('two kinds that look and move differently; unknown kinds fall back to walkers', () => {
  assert.notEqual(KINDS.walker.colors.skin, KINDS.runner.colors.skin);
  assert.ok(KINDS.runner.height > KINDS.walker.height);
  assert.ok(KINDS.runner.cadence > KINDS.walker.cadence);
  assert.equal(kindOf('runner'), 'runner');
  assert.equal(kindOf('toString'), 'walker');
  assert.equal(kindOf(undefined), 'walker');
});

test('walking: the legs swing in antiphase and through a full cycle', () => {
  const j = newJoints();
  jointAngles('walker', 'walk', 0.25, 0, j);
  assert.ok(j.hipL > 0.3 && j.hipR < -0.3, `${j.hipL} ${j.hipR}`);
  assert.equal(j.hipL, -j.hipR);
  jointAngles('walker', 'walk', 0.75, 0, j);
  assert.ok(j.hipL < -0.3);
  assert.equal(j.fall, 0);
});

test('attacking: the arms chop, unlike the walk', () => {
  const j = newJoints();
  const arms = [];
  for (const t of [0, 0.125, 0.25]) {
    jointAngles('runner', 'attack', 0, t, j);
    arms.push(j.armL);
  }
  assert.ok(Math.max(...arms) - Math.min(...arms) > 1.2, arms.join());
});

test('dying: the body falls flat backwards, then sinks', () => {
  const j = newJoints();
  jointAngles('walker', 'dead', 0, 0, j);
  assert.equal(j.fall, -0);
  jointAngles('walker', 'dead', 0, FALL_S / 2, j);
  assert.ok(j.fall < 0 && j.fall > -Math.PI / 2);
  jointAngles('walker', 'dead', 0, FALL_S, j);
  assert.equal(j.fall, -Math.PI / 2);
  assert.equal(j.sink, 0);
  jointAngles('walker', 'dead', 0, SINK_AFTER_S + 10, j);
  assert.equal(j.sink, 1);
});

test('a record eases toward its snapshot pose and its gait advances with distance', () => {
  const rec = newRecord();
  rec.tx = 1;
  rec.tyaw = 3;
  let last = 0;
  for (let i = 0; i < 20; i += 1) {
    advance(rec, 1 / 60);
    assert.ok(rec.x > last);
    last = rec.x;
  }
  assert.ok(rec.x > 0.99, `${rec.x}`);
  assert.ok(Math.abs(rec.yaw - 3) < 0.01);
  const walking = newRecord();
  walking.tx = 0.01;
  const still = newRecord();
  advance(walking, 1 / 60);
  advance(still, 1 / 60);
  assert.ok(still.phase > 0, 'a zombie that stands still still shuffles');
  assert.ok(walking.phase > 1.5 * still.phase, `${walking.phase} vs ${still.phase}`);
});

test('angleDelta takes the short way round', () => {
  assert.ok(Math.abs(angleDelta(3, -3) - (2 * Math.PI - 6)) < 1e-12);
  assert.ok(Math.abs(angleDelta(-3, 3) + (2 * Math.PI - 6)) < 1e-12);
  assert.equal(angleDelta(0.5, 0.7).toFixed(6), '0.200000');
});
