import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  cameraMatrixWorld,
  cameraPose,
  checkIntrinsics,
  distort,
  glPixel,
  projectionFromIntrinsics,
  projectPoint,
  viewIntrinsics,
} from '../play/camera.js';

const INTR = { fx: 520, fy: 515, cx: 331.5, cy: 238.25, width: 640, height: 480 };
const DIST = { k1: -0.28, k2: 0.09, p1: 0.0012, p2: -0.0008, k3: -0.012 };

function close(actual, expected, tol, message) {
  assert.ok(Math.abs(actual - expected) <= tol, `${message}: ${actual} vs ${expected}`);
}

function rng(seed) {
  let s = seed >>> 0;
  return () => {
    s = (s * 1664525 + 1013904223) >>> 0;
    return s / 2 ** 32;
  };
}

test('distortion: none without coefficients, radial k1 alone scales by 1 + k1 r²', () => {
  assert.deepEqual(distort(0.3, -0.2, {}), [0.3, -0.2]);
  const [xd, yd] = distort(0.3, -0.2, { k1: -0.25 });
  const r2 = 0.09 + 0.04;
  close(xd, 0.3 * (1 - 0.25 * r2), 1e-15, 'x');
  close(yd, -0.2 * (1 - 0.25 * r2), 1e-15, 'y');
});

test('distortion: the full Brown–Conrady terms (OpenCV order k1 k2 p1 p2 k3)', () => {
  const x = 0.41;
  const y = 0.27;
  const r2 = x * x + y * y;
  const radial = 1 + DIST.k1 * r2 + DIST.k2 * r2 ** 2 + DIST.k3 * r2 ** 3;
  const [xd, yd] = distort(x, y, DIST);
  close(xd, x * radial + 2 * DIST.p1 * x * y + DIST.p2 * (r2 + 2 * x * x), 1e-15, 'x');
  close(yd, y * radial + DIST.p1 * (r2 + 2 * y * y) + 2 * DIST.p2 * x * y, 1e-15, 'y');
  // Barrel: a point far off-axis is pulled toward the centre.
  assert.ok(Math.hypot(xd, yd) < Math.hypot(x, y));
});

test('camera pose: robot yaw and the mount offset (forward, right, up)', () => {
  const offset = { forward: 0.075, right: -0.05, up: -0.055 };
  const east = cameraPose({ x: 1, y: 2, yaw: 0 }, offset, 0.12);
  assert.deepEqual(east.forward, [1, 0, 0]);
  assert.deepEqual(east.right, [0, -1, 0]);
  close(east.position[0], 1.075, 1e-12, 'x');
  close(east.position[1], 2.05, 1e-12, 'right is -y when facing +x');
  close(east.position[2], 0.065, 1e-12, 'z');
  const north = cameraPose({ x: 1, y: 2, yaw: Math.PI / 2 }, offset, 0.12);
  close(north.forward[1], 1, 1e-12, 'forward');
  close(north.right[0], 1, 1e-12, 'right is +x when facing +y');
  close(north.position[0], 0.95, 1e-12, 'x');
  close(north.position[1], 2.075, 1e-12, 'y');
});

test('camera pose: a positive pitch raises the view, the axes stay orthonormal', () => {
  const pose = cameraPose({ x: 0, y: 0, yaw: Math.PI / 2 }, { pitch: 0.2 }, 0.1);
  close(pose.forward[2], Math.sin(0.2), 1e-12, 'forward rises');
  close(pose.forward[1], Math.cos(0.2), 1e-12, 'forward along +y');
  close(pose.down[2], -Math.cos(0.2), 1e-12, 'down');
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  close(dot(pose.forward, pose.down), 0, 1e-12, 'forward ⟂ down');
  close(dot(pose.right, pose.down), 0, 1e-12, 'right ⟂ down');
  // The view looks up, so the horizon straight ahead drops below the principal point.
  const [u, v] = projectPoint([0, 1000, 0.1], pose, INTR);
  close(u, INTR.cx, 1e-9, 'u');
  close(v, INTR.cy + INTR.fy * Math.tan(0.2), 1e-9, 'v');
});

test('world -> three: the camera matrix is a right-handed rotation, -z forward, +y up', () => {
  const offset = { forward: 0.1, right: 0.02, pitch: -0.15 };
  const pose = cameraPose({ x: 0.3, y: -0.7, yaw: 2.1 }, offset, 0.08);
  const m = cameraMatrixWorld(pose);
  const col = (i) => m.slice(4 * i, 4 * i + 3);
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [
    a[1] * b[2] - a[2] * b[1],
    a[2] * b[0] - a[0] * b[2],
    a[0] * b[1] - a[1] * b[0],
  ];
  for (let i = 0; i < 3; i += 1) close(dot(col(i), col(i)), 1, 1e-12, `unit column ${i}`);
  close(dot(col(0), col(1)), 0, 1e-12, 'x·y');
  cross(col(0), col(1)).forEach((v, i) => close(v, col(2)[i], 1e-12, 'x × y = z'));
  col(1).forEach((v, i) => close(v, -pose.down[i], 1e-12, '+y is image up'));
  col(2).forEach((v, i) => close(v, -pose.forward[i], 1e-12, '-z is forward'));
  assert.deepEqual(m.slice(12, 15), pose.position);
});

test('projection from intrinsics: the GL path lands on the pinhole pixel', () => {
  const random = rng(7);
  const proj = projectionFromIntrinsics(INTR, 0.01, 50);
  for (let i = 0; i < 200; i += 1) {
    const robot = { x: random() * 2, y: random() * 2, yaw: (random() - 0.5) * 2 * Math.PI };
    const pitch = (random() - 0.5) * 0.4;
    const pose = cameraPose(robot, { forward: 0.07, right: -0.03, up: 0.02, pitch }, 0.1);
    const dist = 0.2 + random() * 3;
    const side = (random() - 0.5) * dist;
    const point = [
      pose.position[0] + pose.forward[0] * dist + pose.right[0] * side,
      pose.position[1] + pose.forward[1] * dist + pose.right[1] * side,
      random() * 0.3,
    ];
    const expected = projectPoint(point, pose, INTR);
    const actual = glPixel(point, cameraMatrixWorld(pose), proj, INTR.width, INTR.height);
    close(actual[0], expected[0], 1e-6, 'u');
    close(actual[1], expected[1], 1e-6, 'v');
  }
});

test('projection: a floor point straight ahead lies below the principal point', () => {
  const pose = cameraPose({ x: 0, y: 0, yaw: 0.4 }, {}, 0.1);
  const ahead = [Math.cos(0.4) * 2, Math.sin(0.4) * 2, 0];
  const [u, v] = projectPoint(ahead, pose, INTR);
  close(u, INTR.cx, 1e-9, 'u');
  close(v, INTR.cy + (INTR.fy * 0.1) / 2, 1e-9, 'v');
  assert.equal(projectPoint([-1, 0, 0], cameraPose({ x: 0, y: 0, yaw: 0 }, {}), INTR), null);
});

test('projection: near and far bound the depth range', () => {
  assert.throws(() => projectionFromIntrinsics(INTR, 0, 10), RangeError);
  assert.throws(() => projectionFromIntrinsics(INTR, 5, 1), RangeError);
  const proj = projectionFromIntrinsics(INTR, 0.5, 10);
  const depth = (z) => (proj[10] * -z + proj[14]) / z; // NDC z of a point at distance z
  close(depth(0.5), -1, 1e-12, 'near plane');
  close(depth(10), 1, 1e-12, 'far plane');
});

test('view intrinsics: the stream covers the view, pixel centres scale exactly', () => {
  const view = viewIntrinsics(INTR, 960, 540);
  const scale = 960 / 640; // the wider view: 640x480 scaled by 1.5 to 960x720, cropped to 540
  close(view.fx, INTR.fx * scale, 1e-12, 'fx');
  const pose = cameraPose({ x: 0, y: 0, yaw: 0 }, {}, 0.1);
  for (const point of [
    [1, 0.3, 0],
    [0.6, -0.2, 0.05],
  ]) {
    const [u, v] = projectPoint(point, pose, INTR);
    const [U, V] = projectPoint(point, pose, view);
    close(U, scale * (u + 0.5) - 0.5, 1e-9, 'U');
    close(V, scale * (v + 0.5) - 0.5 - 90, 1e-9, 'V (cropped 90 px at the top)');
  }
  const tall = viewIntrinsics(INTR, 400, 800);
  close(tall.fy, (INTR.fy * 800) / 480, 1e-12, 'the taller view scales by height');
});

test('intrinsics are validated where they enter', () => {
  assert.equal(checkIntrinsics({ ...INTR, dist: DIST }).fx, 520);
  assert.throws(() => checkIntrinsics({ ...INTR, fx: '520' }), /intrinsics.fx/);
  assert.throws(() => checkIntrinsics({ ...INTR, height: 0 }), RangeError);
  assert.throws(() => checkIntrinsics({ ...INTR, dist: { k1: NaN } }), /dist.k1/);
  assert.throws(() => checkIntrinsics(null), TypeError);
});
