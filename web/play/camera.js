// Pure camera math of the player page: no DOM, no three.js, tested with `node --test web/test/`.
//
// Conventions. World frame: right-handed, z up, metres (docs/architecture.md). Pixels: OpenCV's, origin at
// the top-left pixel's centre, x right, y down. The robot camera (OpenCV frame) looks along the
// robot's forward, image x to the robot's right, image y down. three.js's camera looks along its
// -z with +y up; `cameraMatrixWorld` is the one place where the two meet.

/** Brown–Conrady distortion of a normalized ideal point (x, y) -> [xd, yd] (OpenCV's model). */
export function distort(x, y, dist) {
  const { k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0 } = dist ?? {};
  const r2 = x * x + y * y;
  const radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return [
    x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
    y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y,
  ];
}

/**
 * The intrinsics of the view: the stream's image scaled to cover a viewW x viewH canvas (the
 * video fills the view, cropped on the long side), centred. Pixel centres map exactly: a stream
 * pixel u lands at view pixel s (u + 1/2) - 1/2 + ox.
 */
export function viewIntrinsics(intr, viewW, viewH) {
  const scale = Math.max(viewW / intr.width, viewH / intr.height);
  const ox = (viewW - scale * intr.width) / 2;
  const oy = (viewH - scale * intr.height) / 2;
  return {
    fx: intr.fx * scale,
    fy: intr.fy * scale,
    cx: scale * (intr.cx + 0.5) - 0.5 + ox,
    cy: scale * (intr.cy + 0.5) - 0.5 + oy,
    width: viewW,
    height: viewH,
  };
}

/**
 * An OpenGL projection matrix from pinhole intrinsics (column-major, as three's Matrix4.elements):
 * a point the pinhole puts at pixel (u, v) lands on that pixel's centre in a width x height viewport.
 */
export function projectionFromIntrinsics({ fx, fy, cx, cy, width, height }, near, far) {
  if (!(near > 0 && far > near)) throw new RangeError(`need 0 < near < far, got ${near}, ${far}`);
  const a = -(far + near) / (far - near);
  const b = (-2 * far * near) / (far - near);
  // Rows: [2fx/W, 0, 1 - 2(cx+½)/W, 0], [0, 2fy/H, 2(cy+½)/H - 1, 0], [0, 0, a, b], [0, 0, -1, 0].
  return [
    (2 * fx) / width, 0, 0, 0,
    0, (2 * fy) / height, 0, 0,
    1 - (2 * (cx + 0.5)) / width, (2 * (cy + 0.5)) / height - 1, a, -1,
    0, 0, b, 0,
  ]; // prettier-ignore
}

/**
 * The camera's pose in the world (arena/model/fpv.py's convention): the robot pose {x, y, yaw}
 * composed with the mount offset {forward, right, up, pitch} (metres, radians), `up` counted from
 * `baseHeight` (the robot's marker_height_m). The camera looks along the robot's forward, raised
 * by `pitch` (nose up when positive). Returns the position and the camera's axes in world
 * coordinates (OpenCV: x right, y down, z along the optical axis).
 */
export function cameraPose(robot, offset, baseHeight = 0) {
  const c = Math.cos(robot.yaw);
  const s = Math.sin(robot.yaw);
  const { forward: f = 0, right: r = 0, up = 0, pitch = 0 } = offset ?? {};
  const cp = Math.cos(pitch);
  const sp = Math.sin(pitch);
  return {
    position: [robot.x + f * c + r * s, robot.y + f * s - r * c, baseHeight + up],
    right: [s, -c, 0],
    down: [sp * c, sp * s, -cp],
    forward: [cp * c, cp * s, sp],
  };
}

/**
 * The world frame mapped to three's camera convention: the camera's matrixWorld (column-major)
 * with its +x = image right, +y = image up, -z = the viewing direction, at the camera position.
 * The three.js scene itself stays in world coordinates (z up).
 */
export function cameraMatrixWorld(pose) {
  const [rx, ry, rz] = pose.right;
  const [dx, dy, dz] = pose.down;
  const [fx, fy, fz] = pose.forward;
  const [px, py, pz] = pose.position;
  return [rx, ry, rz, 0, -dx, -dy, -dz, 0, -fx, -fy, -fz, 0, px, py, pz, 1];
}

/** Project a world point through the camera to pixels [u, v] (null behind it); dist optional. */
export function projectPoint(point, pose, intr, dist) {
  const d = [point[0] - pose.position[0], point[1] - pose.position[1], point[2] - pose.position[2]];
  const dot = (a) => a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
  const z = dot(pose.forward);
  if (z <= 0) return null;
  let x = dot(pose.right) / z;
  let y = dot(pose.down) / z;
  if (dist) [x, y] = distort(x, y, dist);
  return [intr.fx * x + intr.cx, intr.fy * y + intr.cy];
}

/** Apply a column-major 4x4 matrix to a point [x, y, z] -> [x, y, z, w]. */
export function applyMatrix4(m, [x, y, z]) {
  return [0, 1, 2, 3].map((i) => m[i] * x + m[4 + i] * y + m[8 + i] * z + m[12 + i]);
}

/** Invert a rigid column-major 4x4 (rotation + translation) matrix. */
export function invertRigid(m) {
  const t = [m[12], m[13], m[14]];
  const out = new Array(16).fill(0);
  for (let i = 0; i < 3; i += 1) {
    for (let j = 0; j < 3; j += 1) out[4 * i + j] = m[4 * j + i];
    out[12 + i] = -(m[4 * i] * t[0] + m[4 * i + 1] * t[1] + m[4 * i + 2] * t[2]);
  }
  out[15] = 1;
  return out;
}

/** World point -> view pixel [u, v] through the GL path (view, projection, viewport). */
export function glPixel(point, worldMatrix, projection, width, height) {
  const [x, y, z] = applyMatrix4(invertRigid(worldMatrix), point);
  const clip = applyMatrix4(projection, [x, y, z]);
  const ndcX = clip[0] / clip[3];
  const ndcY = clip[1] / clip[3];
  return [((ndcX + 1) / 2) * width - 0.5, ((1 - ndcY) / 2) * height - 0.5];
}

/** Validate the camera description a client receives on join; throws a clear error. */
export function checkIntrinsics(intr) {
  for (const key of ['fx', 'fy', 'cx', 'cy', 'width', 'height']) {
    if (!Number.isFinite(intr?.[key])) throw new TypeError(`intrinsics.${key} must be a number`);
  }
  if (intr.fx <= 0 || intr.fy <= 0 || intr.width <= 0 || intr.height <= 0) {
    throw new RangeError('intrinsics: fx, fy, width and height must be positive');
  }
  for (const key of ['k1', 'k2', 'p1', 'p2', 'k3']) {
    const value = intr.dist?.[key] ?? 0;
    if (!Number.isFinite(value)) throw new TypeError(`intrinsics.dist.${key} must be a number`);
  }
  return intr;
}
