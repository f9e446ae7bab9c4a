// The HUD over the player view (DOM, text only: nothing from the server is parsed as markup):
// lives, score, round, zombies left, the fire cooldown, a hit flash on the side of the hit,
// arrows to zombies outside the view, a minimap, latency and the connection and camera state in
// words.
import {
  connectionText,
  halfFovOf,
  latencyText,
  minimapTransform,
  offscreenArrows,
  sideOf,
} from './hud-logic.js';

function el(tag, className, parent) {
  const node = document.createElement(tag);
  if (className) node.className = className;
  parent?.append(node);
  return node;
}

export class Hud {
  constructor(root) {
    this.root = root;
    root.classList.add('hud');
    const stats = el('div', 'hud-stats', root);
    this.lives = el('span', 'hud-lives', stats);
    this.score = el('span', 'hud-score', stats);
    this.round = el('span', 'hud-round', stats);
    this.left = el('span', 'hud-left', stats);
    const cooldown = el('div', 'hud-cooldown', root);
    this.cooldownBar = el('div', 'hud-cooldown-bar', cooldown);
    this.status = el('div', 'hud-status', root);
    this.status.setAttribute('role', 'status');
    this.statusText = el('div', '', this.status);
    this.statusDetail = el('div', 'hud-detail', this.status);
    this.latency = el('div', 'hud-latency', root);
    this.note = el('div', 'hud-note', root);
    this.note.hidden = true;
    this.flash = el('div', 'hud-flash', root);
    this.arrows = el('div', 'hud-arrows', root);
    this.arrowPool = [];
    this.map = el('canvas', 'hud-minimap', root);
    this.map.width = 180;
    this.map.height = 120;
    this.ctx = this.map.getContext('2d');
    this.bounds = null;
    this.obstacles = [];
  }

  setArena(bounds, obstacles = []) {
    this.bounds = bounds;
    this.obstacles = obstacles;
  }

  /** Player figures: {lives, score, round, zombies_left}. */
  setPlayer({ lives = 0, score = 0, round = 0, zombies_left: left = 0 }) {
    this.lives.textContent = `${'♥'.repeat(Math.max(0, Math.min(lives, 10)))}${lives <= 0 ? 'out' : ''}`;
    this.lives.setAttribute('aria-label', `${lives} lives`);
    this.score.textContent = `Score ${score}`;
    this.round.textContent = `Round ${round}`;
    this.left.textContent = `Zombies left ${left}`;
  }

  /** The fire cooldown: the share of the wait left (0: ready to fire). */
  setCooldown(left) {
    this.cooldownBar.style.transform = `scaleX(${1 - Math.min(Math.max(left, 0), 1)})`;
  }

  /** The socket, freeze and camera state (`detail`: a smaller line), the video's age, latencies (ms). */
  setLink(link, videoMs, inputMs) {
    const text = connectionText(link);
    this.statusText.textContent = text;
    this.statusDetail.textContent = text && text === link.camera ? link.detail ?? '' : '';
    this.status.hidden = text === '';
    this.latency.textContent = latencyText(videoMs, inputMs);
  }

  /** A standing remark under the figures ('' hides it), e.g. an uncalibrated camera; `why` on hover. */
  setNote(text, why = '') {
    this.note.textContent = text;
    this.note.title = why;
    this.note.hidden = text === '';
  }

  /** Flash the side a hit came from: `bearing` from the robot's heading (radians, ccw). */
  hit(bearing) {
    const side = sideOf(bearing);
    this.flash.dataset.side = side;
    this.flash.classList.remove('on');
    void this.flash.offsetWidth; // restart the CSS animation
    this.flash.classList.add('on');
    return side;
  }

  /** Arrows at the view's sides for zombies it does not show; the minimap. */
  draw(robot, zombies, view, robots = []) {
    const arrows = view ? offscreenArrows(robot, zombies, halfFovOf(view)) : [];
    while (this.arrowPool.length < arrows.length) this.arrowPool.push(el('div', 'hud-arrow', this.arrows));
    this.arrowPool.forEach((node, i) => {
      const a = arrows[i];
      node.hidden = a === undefined;
      if (!a) return;
      node.dataset.side = a.side;
      // Nearer zombies higher up the side; the arrow turns toward the bearing.
      node.style.top = `${20 + Math.min(a.distance / 3, 1) * 60}%`;
      node.style.opacity = `${Math.max(0.35, 1 - a.distance / 3)}`;
    });
    this.#minimap(robot, zombies, robots);
  }

  #minimap(robot, zombies, robots) {
    const { ctx, map, bounds } = this;
    ctx.clearRect(0, 0, map.width, map.height);
    if (!bounds) return;
    const { toMap, scale } = minimapTransform(bounds, map.width, map.height);
    const [x0, y0] = toMap(bounds.x_min, bounds.y_max);
    ctx.fillStyle = 'rgba(10, 12, 16, 0.6)';
    ctx.strokeStyle = '#ff5a36';
    ctx.fillRect(x0, y0, (bounds.x_max - bounds.x_min) * scale, (bounds.y_max - bounds.y_min) * scale);
    ctx.strokeRect(x0, y0, (bounds.x_max - bounds.x_min) * scale, (bounds.y_max - bounds.y_min) * scale);
    ctx.fillStyle = 'rgba(91, 140, 255, 0.8)';
    for (const o of this.obstacles) {
      const [u, v] = toMap(o.x, o.y);
      const r = (o.radius ?? Math.max(o.size_x, o.size_y) / 2) * scale;
      ctx.fillRect(u - r, v - r, 2 * r, 2 * r);
    }
    for (const z of zombies) {
      if (z.state === 'dead') continue;
      const [u, v] = toMap(z.x, z.y);
      ctx.fillStyle = z.kind === 'runner' ? '#ff4a3a' : '#8fd45a';
      ctx.fillRect(u - 2, v - 2, 4, 4);
    }
    ctx.fillStyle = '#9ab';
    for (const r of robots) {
      const [u, v] = toMap(r.x, r.y);
      ctx.fillRect(u - 3, v - 3, 6, 6);
    }
    // This robot: a triangle along its heading.
    const [u, v] = toMap(robot.x, robot.y);
    ctx.save();
    ctx.translate(u, v);
    ctx.rotate(-robot.yaw);
    ctx.fillStyle = '#fff';
    ctx.beginPath();
    ctx.moveTo(7, 0);
    ctx.lineTo(-4, 4);
    ctx.lineTo(-4, -4);
    ctx.closePath();
    ctx.fill();
    ctx.restore();
  }
}
