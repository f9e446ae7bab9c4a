import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  addPoint, canvasSize, drawable, makeView, onPaper, pointsOffPaper,
} from '../draw/geometry.js';

test('the view maps world metres to canvas pixels and back, y up', () => {
  const view = makeView([0, 0, 2, 1], 420, 220, 10);
  assert.equal(view.scale, 200);
  assert.deepEqual(view.toCanvas(0, 0), [10, 210]);
  assert.deepEqual(view.toCanvas(2, 1), [410, 10]);
  const [x, y] = view.toWorld(110, 110);
  assert.ok(Math.abs(x - 0.5) < 1e-9 && Math.abs(y - 0.5) < 1e-9);
});

test('the canvas keeps the box aspect within the limits', () => {
  assert.deepEqual(canvasSize([0, 0, 2, 1], 1000, 800), [1000, 500]);
  assert.deepEqual(canvasSize([0, 0, 1, 2], 1000, 800), [400, 800]);
});

test('strokes are thinned to a step and points off the paper are counted', () => {
  const stroke = [];
  for (const p of [[0, 0], [0.001, 0], [0.006, 0], [0.02, 0]]) addPoint(stroke, p, 0.005);
  assert.deepEqual(stroke, [[0, 0], [0.006, 0], [0.02, 0]]);
  const paper = [0, 0, 1, 1];
  assert.ok(onPaper(paper, [1, 1]) && !onPaper(paper, [1.01, 0.5]));
  assert.equal(pointsOffPaper([[[0.5, 0.5], [1.2, 0.5]], [[-0.1, 0], [2, 2]]], paper), 3);
  assert.deepEqual(drawable([[[0, 0]], [[0, 0], [1, 1]]]), [[[0, 0], [1, 1]]]);
});
