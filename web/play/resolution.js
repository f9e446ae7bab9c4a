// Dynamic resolution: the drawing buffer's scale follows the frame time, so a slow (software
// WebGL) machine keeps its frame rate at the cost of sharpness. Pure; tested under node.

export class ResolutionGovernor {
  /**
   * `slowMs`: a window whose mean frame time is above this lowers the scale by `step`;
   * `fastMs`: below this raises it (well apart, so that one step does not undo the other).
   */
  constructor({ min = 0.5, max = 1, step = 0.125, slowMs = 30, fastMs = 18, windowMs = 1000 } = {}) {
    Object.assign(this, { min, max, step, slowMs, fastMs, windowMs });
    this.scale = max;
    this.start = null;
    this.sum = 0;
    this.count = 0;
  }

  /** Count one frame of `ms` ending at `now` (ms); returns the new scale when it changes. */
  sample(ms, now) {
    if (this.start === null) this.start = now;
    this.sum += ms;
    this.count += 1;
    if (now - this.start < this.windowMs) return null;
    const mean = this.sum / this.count;
    this.start = now;
    this.sum = 0;
    this.count = 0;
    let next = this.scale;
    if (mean > this.slowMs) next = Math.max(this.min, this.scale - this.step);
    else if (mean < this.fastMs) next = Math.min(this.max, this.scale + this.step);
    if (next === this.scale) return null;
    this.scale = next;
    return next;
  }
}
