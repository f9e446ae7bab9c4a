// Every overhead camera at a glance (with more than one): one tile per camera (its newest frame with the markers the
// server drew, its name and status in the colour of its floor outline on the map).
import { el } from '../shared/common.js';

const COLOURS = ['#1e88e5', '#8e24aa', '#00897b', '#f4511e', '#6d4c41', '#3949ab'];

/** The colour of camera number `index` (config order), the same on the tiles and the map. */
export function cameraColour(index) {
  return COLOURS[index % COLOURS.length];
}

/**
 * What placed a camera at its last lock, for the cameras table: the world frame's markers, the
 * mapped ones, the reprojection error, and the markers left out because they are not where the
 * map has them ("origin 10 + map 20, 21 · 0.12 px · left out 22"); '–' before the lock.
 * @param {import('../shared/wire.js').Placement | null | undefined} placement
 * @param {string} [frame] the world frame (origin_marker, corner_markers or camera)
 */
export function placementText(placement, frame = '') {
  if (!placement) return '–';
  const { markers, map_markers: mapped, left_out: leftOut, reprojection_px: px } = placement;
  const own = markers.filter((m) => !mapped.includes(m));
  const name = { origin_marker: 'origin', corner_markers: 'corners' }[frame];
  const parts = [own.length ? `${name ? `${name} ` : ''}${own.join(', ')}` : '', mapped.length ? `map ${mapped.join(', ')}` : ''];
  const placedBy = parts.filter(Boolean).join(' + ') || 'robot markers';
  const error = Number.isFinite(px) ? ` · ${px.toFixed(2)} px` : '';
  return `${placedBy}${error}${leftOut.length ? ` · left out ${leftOut.join(', ')}` : ''}`;
}

/**
 * Keep one tile per camera in `container`; `onPick(name)` when a tile is clicked.
 * @param {HTMLElement} container
 * @param {import('../shared/wire.js').CameraStats[]} cameras
 * @param {(name: string) => void} onPick
 */
export function renderCameraTiles(container, cameras, onPick) {
  container.hidden = cameras.length < 2; // one camera: the large picture above is all of it
  cameras.forEach((s, index) => {
    let tile = /** @type {HTMLElement | null} */ (container.querySelector(`[data-camera="${CSS.escape(s.camera)}"]`));
    if (!tile) {
      const img = el('img', '', { alt: `camera ${s.camera}` });
      tile = el('figure', '', { 'data-camera': s.camera });
      tile.append(img, el('figcaption', ''));
      tile.addEventListener('click', () => onPick(s.camera));
      container.append(tile);
    }
    tile.style.borderColor = cameraColour(index);
    tile.dataset.status = s.status;
    const caption = /** @type {HTMLElement} */ (tile.querySelector('figcaption'));
    caption.textContent = `${s.camera}: ${s.detail ? `${s.status} (${s.detail})` : s.status}`;
  });
}

/**
 * Fetch each tile's newest frame (a failed one keeps the last picture).
 * @param {HTMLElement} container
 * @param {() => boolean} closed
 */
export function refreshCameraTiles(container, closed) {
  if (container.hidden) return;
  for (const tile of /** @type {NodeListOf<HTMLElement>} */ (container.querySelectorAll('figure[data-camera]'))) {
    const img = /** @type {HTMLImageElement} */ (tile.querySelector('img'));
    const next = new Image();
    next.onload = () => { if (!closed()) img.src = next.src; };
    next.src = `/api/operator/cameras/${encodeURIComponent(tile.dataset.camera ?? '')}/preview.jpg?t=${Date.now()}`;
  }
}

/**
 * Each camera's floor outline on the map, in its colour, dashed when it is not tracking.
 * @param {CanvasRenderingContext2D} ctx
 * @param {{x: (v: number) => number, y: (v: number) => number}} t
 * @param {import('../shared/wire.js').CameraStats[]} cameras
 */
export function drawCameraViews(ctx, t, cameras) {
  ctx.save();
  ctx.font = '12px system-ui, sans-serif';
  cameras.forEach((s, index) => {
    const outline = s.view_m;
    if (!outline || outline.length < 3) return;
    const colour = cameraColour(index);
    ctx.beginPath();
    outline.forEach(([x, y], i) => (i ? ctx.lineTo(t.x(x), t.y(y)) : ctx.moveTo(t.x(x), t.y(y))));
    ctx.closePath();
    ctx.globalAlpha = 0.08;
    ctx.fillStyle = colour;
    ctx.fill();
    ctx.globalAlpha = 1;
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2;
    ctx.setLineDash(s.status === 'ok' ? [] : [6, 4]);
    ctx.stroke();
    // The name near the middle of its outline, a little above it (the overlap holds two).
    const cx = outline.reduce((sum, [x]) => sum + x, 0) / outline.length;
    const ys = outline.map(([, y]) => y);
    const top = Math.max(...ys) - 0.12 * (Math.max(...ys) - Math.min(...ys));
    ctx.fillStyle = colour;
    ctx.textAlign = 'center';
    ctx.fillText(`camera ${s.camera}${s.status === 'ok' ? '' : ` (${s.status})`}`, t.x(cx), t.y(top));
  });
  ctx.restore();
}

/**
 * The rectangle around every camera's floor outline (the map's extent with no game bounds), or
 * null when no camera has one yet.
 * @param {import('../shared/wire.js').CameraStats[]} cameras
 */
export function viewBounds(cameras) {
  const points = cameras.flatMap((s) => s.view_m ?? []);
  if (!points.length) return null;
  const xs = points.map(([x]) => x);
  const ys = points.map(([, y]) => y);
  return { x_min: Math.min(...xs), y_min: Math.min(...ys), x_max: Math.max(...xs), y_max: Math.max(...ys) };
}
