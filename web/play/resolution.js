// Dynamic resolution: the drawing buffer's scale follows the frame time, so a slow (software
// WebGL) machine keeps its frame rate at the cost of sharpness. Pure; tested under node.

export class ResolutionGovernor {
  /**
   * `slowMs`: a window whose mean frame time is above this lowers the scale by `step`;
   * `fastMs`: below this raises it (well apart, so that one step does not undo the other).
   * Frame times come in whole display refreshes, so a scale one step above a fast one can be
   * slow: a step up that turns out slow is not tried again for `holdMs`, twice as long after
   * each further failure (up to `maxHoldMs`), instead of every other second.
   */
  constructor({
    min = 0.5,
    max = 1,
    step = 0.125,
    slowMs = 30,
    fastMs = 18,
    windowMs = 1000,
    holdMs = 4000,
    maxHoldMs = 64000,
  } = {}) {
    this.min = min;
    this.max = max;
    this.step = step;
    this.slowMs = slowMs;
    this.fastMs = fastMs;
    this.windowMs = windowMs;
    this.holdMs = holdMs;
    this.maxHoldMs = maxHoldMs;
    this.scale = max;
    this.start = null;
    this.sum = 0;
    this.count = 0;
    this.raisedTo = null; // the scale of the last step up, until the next change
    this.ceiling = Infinity; // a scale that was too slow after a step up to it...
    this.holdUntil = -Infinity; // ...not tried again before this time (ms)
    this.hold = holdMs;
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
    if (mean > this.slowMs) {
      next = Math.max(this.min, this.scale - this.step);
      if (this.raisedTo === this.scale) {
        this.ceiling = this.scale;
        this.holdUntil = now + this.hold;
        this.hold = Math.min(2 * this.hold, this.maxHoldMs);
      }
    } else {
      if (this.scale >= this.ceiling) {
        this.ceiling = Infinity; // the scale that failed before keeps up now
        this.hold = this.holdMs;
      }
      const up = Math.min(this.max, this.scale + this.step);
      if (mean < this.fastMs && !(up >= this.ceiling && now < this.holdUntil)) next = up;
    }
    if (next === this.scale) return null;
    this.raisedTo = next > this.scale ? next : null;
    this.scale = next;
    return next;
  }
}
