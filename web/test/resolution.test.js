import assert from 'node:assert/strict';
import { test } from 'node:test';

import { ResolutionGovernor } from '../play/resolution.js';

function run(governor, frameMs, seconds, t0 = 0) {
  const changes = [];
  let t = t0;
  while (t < t0 + seconds * 1000) {
    t += frameMs(governor.scale);
    const scale = governor.sample(frameMs(governor.scale), t);
    if (scale !== null) changes.push(scale);
  }
  return { changes, t };
}

test('a slow machine steps the scale down until frames are fast enough, then holds', () => {
  const governor = new ResolutionGovernor();
  // Fill-bound: 48 ms at full scale, proportional to the pixel count.
  const { changes } = run(governor, (s) => 48 * s * s, 10);
  assert.deepEqual(changes, [0.875, 0.75]);
  assert.equal(governor.scale, 0.75); // 27 ms: between fast and slow, no oscillation
});

test('never below the minimum; back up when there is headroom', () => {
  const governor = new ResolutionGovernor({ min: 0.5 });
  const slow = run(governor, () => 80, 10);
  assert.equal(governor.scale, 0.5);
  assert.equal(slow.changes.at(-1), 0.5);
  run(governor, () => 16.7, 10, slow.t);
  assert.equal(governor.scale, 1);
});

test('a fast machine keeps full resolution', () => {
  const governor = new ResolutionGovernor();
  assert.deepEqual(run(governor, () => 16.7, 5).changes, []);
  assert.equal(governor.scale, 1);
});
