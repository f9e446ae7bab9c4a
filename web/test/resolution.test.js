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

test('frame times in whole refreshes: a step up that turns out slow is retried ever more rarely', () => {
  const governor = new ResolutionGovernor();
  // 24 ms of work at full scale, proportional to the pixel count, shown at a 60 Hz refresh:
  // 0.75 fits one refresh (13.5 ms), 0.875 needs two (18.4 ms of work: 33.3 ms a frame).
  const vsync = (s) => Math.ceil((24 * s * s) / 16.7) * 16.7;
  let t = 0;
  let atFast = 0;
  const changes = [];
  while (t < 120_000) {
    const ms = vsync(governor.scale);
    t += ms;
    if (governor.scale === 0.75) atFast += ms;
    const scale = governor.sample(ms, t);
    if (scale !== null) changes.push(scale);
  }
  assert.deepEqual(changes.slice(0, 2), [0.875, 0.75]);
  assert.ok(changes.length <= 14, `${changes.length} changes: ${changes}`); // every other second: 120
  assert.ok(atFast / t > 0.9, `${atFast / t}`);
  assert.ok(changes.every((s) => s === 0.75 || s === 0.875), `${changes}`);
});

test('a scale that failed once is used again when it keeps up later', () => {
  const governor = new ResolutionGovernor();
  const busy = (s) => Math.ceil((24 * s * s) / 16.7) * 16.7;
  const busyRun = run(governor, busy, 20);
  assert.equal(governor.scale, 0.75);
  run(governor, () => 16.7, 80, busyRun.t); // the machine got quiet
  assert.equal(governor.scale, 1);
});
