import assert from 'node:assert/strict';
import { test } from 'node:test';

import { FramePacer } from '../play/pacing.js';

const REFRESH = 1000 / 60;

// A render loop on a 60 Hz display: `cost(interval)` is how many refreshes a render takes to
// finish (a render is only attempted when the pacer says it is due and the last one is done).
function run(pacer, cost, seconds, t0 = 0) {
  const intervals = [];
  const changes = []; // [time, new interval]
  const frames = [];
  let t = t0;
  let last = 0;
  let busyUntil = -Infinity;
  while (t < t0 + seconds * 1000) {
    t += REFRESH;
    pacer.tick(t);
    if (t < busyUntil || !pacer.due(t, last)) continue;
    if (last) {
      frames.push(t - last);
      const changed = pacer.sample(t - last, t);
      if (changed !== null) {
        intervals.push(changed);
        changes.push([t, changed]);
      }
    }
    last = t;
    busyUntil = t + (cost(pacer.interval) - 0.5) * REFRESH;
  }
  return { intervals, changes, frames, t };
}

test('a machine that keeps up renders on every refresh', () => {
  const pacer = new FramePacer();
  const { intervals, frames } = run(pacer, () => 1, 10);
  assert.deepEqual(intervals, []);
  assert.equal(pacer.interval, 1);
  assert.ok(frames.every((ms) => Math.abs(ms - REFRESH) < 0.01));
  assert.ok(Math.abs(pacer.refreshMs - REFRESH) < 0.01);
});

test('a machine whose renders take longer than a refresh renders on every other one, evenly', () => {
  const pacer = new FramePacer();
  // Every third render misses its refresh at full rate: a 16.7/33.3 ms mix.
  let n = 0;
  const { intervals, frames } = run(pacer, (interval) => (interval === 1 && ++n % 3 === 0 ? 2 : 1), 6);
  assert.deepEqual(intervals, [2]);
  const settled = frames.slice(-100);
  assert.ok(settled.every((ms) => Math.abs(ms - 2 * REFRESH) < 0.01), `settled: ${settled}`);
});

test('the full rate is tried again after a hold, ever more rarely while it fails', () => {
  const pacer = new FramePacer({ holdMs: 4000, maxHoldMs: 16000 });
  let n = 0;
  const slow = (interval) => (interval === 1 && ++n % 3 === 0 ? 2 : 1);
  const { intervals, changes, t } = run(pacer, slow, 60);
  // Down after the first window; a trial at 1 after holds of 4, 8, 16 and 16 s, each back down
  // at its third late render (every third render is late: within ten renders).
  assert.deepEqual(intervals, [2, 1, 2, 1, 2, 1, 2, 1, 2]);
  const holds = [];
  for (let i = 1; i < changes.length; i += 2) holds.push((changes[i][0] - changes[i - 1][0]) / 1000);
  // (a trial starts at the first window's end after its hold: up to a window later)
  [4, 8, 16, 16].forEach((hold, i) => assert.ok(holds[i] >= hold && holds[i] <= hold + 1.1, `holds: ${holds}`));
  for (let i = 2; i < changes.length; i += 2) assert.ok(changes[i][0] - changes[i - 1][0] <= 10 * 2 * REFRESH);
  // Once the machine keeps up again, the next trial stays at the full rate.
  run(pacer, () => 1, 20, t);
  assert.equal(pacer.interval, 1);
});

test('a render on a new video frame off the interval is not late, nor is one at a longer interval', () => {
  const pacer = new FramePacer();
  pacer.interval = 2;
  assert.equal(pacer.due(1000, 1000 - REFRESH), false);
  assert.equal(pacer.due(1000, 1000 - 2 * REFRESH), true);
  assert.equal(pacer.due(1000, 0), true); // nothing drawn yet
  pacer.sample(REFRESH, 0);
  pacer.sample(2 * REFRESH, 500);
  pacer.sample(3 * REFRESH, 600); // late: one refresh after its turn
  assert.equal(pacer.late, 1);
});

test('the refresh interval is measured from the animation frames, rendered or not', () => {
  const pacer = new FramePacer({ windowMs: 1000 });
  const hz120 = 1000 / 120;
  let t = 0;
  for (let i = 0; i < 130; i += 1) {
    t += hz120;
    pacer.tick(t);
    if (i % 2 === 0) pacer.sample(2 * hz120, t);
  }
  assert.ok(Math.abs(pacer.refreshMs - hz120) < 0.01, `refreshMs: ${pacer.refreshMs}`);
});
