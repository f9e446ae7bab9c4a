// The console's arena map on a canvas: bounds, obstacles, robots (colour by pose source, grey when
// stale, with heading, name and age), zombies and bullets from the game snapshot, and the floor
// each overhead camera sees.
import { age, mapTransform } from '../shared/logic.js';
import { drawCameraViews, viewBounds } from './console-cameras.js';

const SOURCE_COLOURS = { camera: '#2e7d32', odometry: '#ef6c00', fused: '#1565c0' };
const DEFAULT_BOUNDS = { x_min: -1.5, y_min: -1, x_max: 1.5, y_max: 1 };

export function drawMap(canvas, { world, snapshot, poses, now, cameras = [] }) {
  const ctx = canvas.getContext('2d');
  const { width, height } = canvas;
  ctx.clearRect(0, 0, width, height);
  const bounds = world?.bounds ?? viewBounds(cameras) ?? DEFAULT_BOUNDS;
  const t = mapTransform(bounds, width, height);
  ctx.fillStyle = '#f7f9fa';
  ctx.strokeStyle = '#37474f';
  ctx.lineWidth = 2;
  const x0 = t.x(bounds.x_min);
  const y0 = t.y(bounds.y_max);
  ctx.fillRect(x0, y0, t.x(bounds.x_max) - x0, t.y(bounds.y_min) - y0);
  ctx.strokeRect(x0, y0, t.x(bounds.x_max) - x0, t.y(bounds.y_min) - y0);
  grid(ctx, t, bounds);
  drawCameraViews(ctx, t, cameras);

  ctx.fillStyle = '#8d6e63';
  for (const o of world?.obstacles ?? []) {
    if (o.shape === 'cylinder') {
      ctx.beginPath();
      ctx.arc(t.x(o.x), t.y(o.y), o.radius * t.scale, 0, 2 * Math.PI);
      ctx.fill();
    } else {
      ctx.fillRect(t.x(o.x - o.size_x / 2), t.y(o.y + o.size_y / 2), o.size_x * t.scale, o.size_y * t.scale);
    }
  }

  const z = snapshot?.zombies;
  ctx.fillStyle = '#c62828';
  for (let i = 0; i < (z?.id?.length ?? 0); i += 1) {
    ctx.globalAlpha = z.state[i] === 3 ? 0.3 : 1; // dying
    ctx.beginPath();
    ctx.arc(t.x(z.x[i]), t.y(z.y[i]), Math.max(3, 0.05 * t.scale), 0, 2 * Math.PI);
    ctx.fill();
  }
  ctx.globalAlpha = 1;
  const b = snapshot?.bullets;
  ctx.fillStyle = '#fbc02d';
  for (let i = 0; i < (b?.id?.length ?? 0); i += 1) ctx.fillRect(t.x(b.x[i]) - 2, t.y(b.y[i]) - 2, 4, 4);

  ctx.font = '12px system-ui, sans-serif';
  for (const [name, p] of poses) {
    const { x, y, yaw } = p.pose;
    const cx = t.x(x);
    const cy = t.y(y);
    const r = Math.max(6, 0.08 * t.scale);
    ctx.fillStyle = p.stale ? '#9e9e9e' : SOURCE_COLOURS[p.source] ?? '#455a64';
    ctx.beginPath();
    ctx.arc(cx, cy, r, 0, 2 * Math.PI);
    ctx.fill();
    ctx.strokeStyle = '#000';
    ctx.beginPath();
    ctx.moveTo(cx, cy);
    ctx.lineTo(cx + Math.cos(yaw) * r * 1.8, cy - Math.sin(yaw) * r * 1.8);
    ctx.stroke();
    ctx.fillStyle = '#000';
    const when = now === null ? '' : ` ${age(Math.max(0, now - p.t))}`;
    ctx.fillText(`${name} ${p.source}${when}`, cx + r + 3, cy - r);
  }
}

function grid(ctx, t, bounds) {
  ctx.save();
  ctx.strokeStyle = '#dde3e7';
  ctx.lineWidth = 1;
  for (let x = Math.ceil(bounds.x_min * 2) / 2; x <= bounds.x_max; x += 0.5) {
    ctx.beginPath();
    ctx.moveTo(t.x(x), t.y(bounds.y_min));
    ctx.lineTo(t.x(x), t.y(bounds.y_max));
    ctx.stroke();
  }
  for (let y = Math.ceil(bounds.y_min * 2) / 2; y <= bounds.y_max; y += 0.5) {
    ctx.beginPath();
    ctx.moveTo(t.x(bounds.x_min), t.y(y));
    ctx.lineTo(t.x(bounds.x_max), t.y(y));
    ctx.stroke();
  }
  ctx.restore();
}
