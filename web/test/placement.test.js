import assert from 'node:assert/strict';
import { test } from 'node:test';

import { placementText } from '../operator/console-cameras.js';

test('a camera placed by the origin and map markers names both and its error', () => {
  const placement = { markers: [10, 20, 21], map_markers: [20, 21], left_out: [], reprojection_px: 0.123 };
  assert.equal(placementText(placement, 'origin_marker'), 'origin 10 + map 20, 21 · 0.12 px');
  const corners = { markers: [31, 32, 9, 20], map_markers: [], left_out: [], reprojection_px: 0.05 };
  assert.equal(placementText(corners, 'corner_markers'), 'corners 31, 32, 9, 20 · 0.05 px');
});

test('a camera that sees no frame marker is placed by the map alone; a moved marker is named', () => {
  const placement = { markers: [21, 22], map_markers: [21, 22], left_out: [20], reprojection_px: 0.4 };
  assert.equal(placementText(placement, 'origin_marker'), 'map 21, 22 · 0.40 px · left out 20');
});

test('before the lock nothing; the camera frame is placed by the robots', () => {
  assert.equal(placementText(null), '–');
  assert.equal(placementText(undefined, 'origin_marker'), '–');
  const robots = { markers: [], map_markers: [], left_out: [], reprojection_px: 0.31 };
  assert.equal(placementText(robots, 'camera'), 'robot markers · 0.31 px');
});
