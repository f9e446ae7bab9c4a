import assert from 'node:assert/strict';
import { test } from 'node:test';

import { FrameStats, Ring, percentile } from '../play/stats.js';

test('percentile interpolates between ranks; empty is NaN', () => {
  const sorted = Float64Array.from([10, 20, 30, 40, 50]);
  assert.equal(percentile(sorted, 0), 10);
  assert.equal(percentile(sorted, 50), 30);
  assert.equal(percentile(sorted, 100), 50);
  assert.equal(percentile(sorted, 90), 46);
  assert.ok(Number.isNaN(percentile(new Float64Array(), 50)));
});

test('a ring keeps only the newest values', () => {
  const ring = new Ring(3);
  for (const v of [5, 1, 9, 7]) ring.push(v);
  assert.deepEqual([...ring.sorted()], [1, 7, 9]);
  ring.clear();
  assert.equal(ring.sorted().length, 0);
});

test('frame stats: fps p5 comes from the slow frames, latency percentiles from arrivals', () => {
  const stats = new FrameStats(1000);
  for (let i = 0; i < 95; i += 1) stats.frame(16);
  for (let i = 0; i < 5; i += 1) stats.frame(50);
  for (const ms of [20, 22, 24, 60]) stats.arrivalToScreen(ms);
  const s = stats.summary();
  assert.equal(s.frames, 100);
  assert.equal(s.fps.p50, 1000 / 16);
  assert.ok(s.fps.p5 < 1000 / 16 && s.fps.p5 > 20, `p5 ${s.fps.p5}`);
  assert.equal(s.arrival_to_screen_ms.p50, 23);
  assert.ok(s.arrival_to_screen_ms.p99 > 55);
});

test('the newest values of a ring, across its wrap; the HUD median of the recent frames', () => {
  const ring = new Ring(4);
  for (const v of [100, 1, 9, 7, 3, 5]) ring.push(v);
  assert.deepEqual([...ring.newest(3)], [3, 5, 7]);
  assert.deepEqual([...ring.newest(10)], [3, 5, 7, 9]); // only what the ring holds
  const stats = new FrameStats(100);
  assert.ok(Number.isNaN(stats.recentArrivalMs()));
  for (let i = 0; i < 60; i += 1) stats.arrivalToScreen(200); // a slow start...
  for (let i = 0; i < 30; i += 1) stats.arrivalToScreen(25); // ...is not what the HUD says now
  assert.equal(stats.recentArrivalMs(30), 25);
  assert.equal(stats.summary().arrival_to_screen_ms.p50, 200);
});
