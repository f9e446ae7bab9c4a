// Frame pacing: render on every display refresh while the machine keeps up, on every other one
// when it does not, so frame times stay whole and even (a 60 Hz display: 16.7 ms, or 33.3 ms)
// instead of a mix of one, two and three refreshes. A new video frame is drawn on the first
// refresh after its decode whatever the interval (its latency is what players see); only the
// renders in between, which animate the zombies, wait for their turn. Pure; tested under node.

export class FramePacer {
  /**
   * `maxInterval`: the most refreshes between renders; `lateShare`: a window (`windowMs`) in
   * which more than this share of the renders came half a refresh or more after their turn is
   * too slow for the interval. A longer interval is kept for `holdMs` before the shorter one is
   * tried again, twice as long after each trial that fails (up to `maxHoldMs`); a trial ends at
   * its `trialLate`-th late render rather than with its window, since each late render there
   * also delays a video frame's decode. A render that comes due while a video frame is being
   * decoded waits up to `decodeWait` of a refresh for it (PlayerView).
   */
  constructor({
    maxInterval = 2,
    lateShare = 0.1,
    windowMs = 1000,
    holdMs = 8000,
    maxHoldMs = 120000,
    trialLate = 3,
    decodeWait = 0.4,
  } = {}) {
    this.maxInterval = maxInterval;
    this.lateShare = lateShare;
    this.windowMs = windowMs;
    this.holdMs = holdMs;
    this.maxHoldMs = maxHoldMs;
    this.trialLate = trialLate;
    this.decodeWait = decodeWait;
    this.interval = 1; // display refreshes per render
    this.refreshMs = 1000 / 60; // estimated from the animation frames, see `tick`
    this.lastTick = null;
    this.shortest = Infinity; // the shortest animation-frame step in this window
    this.start = null;
    this.renders = 0;
    this.late = 0;
    this.trial = false; // the interval was shortened to see whether the machine keeps up now
    this.hold = holdMs;
    this.holdUntil = -Infinity;
  }

  /** Every animation frame, rendered or not, at its time `now` (ms). */
  tick(now) {
    if (this.lastTick !== null) this.shortest = Math.min(this.shortest, now - this.lastTick);
    this.lastTick = now;
  }

  /** Whether a render is due at `now` when the last one was at `last` (0: none yet). */
  due(now, last) {
    return !last || now - last > (this.interval - 0.5) * this.refreshMs;
  }

  /** Count a render `ms` after the previous one, at `now`; returns the new interval when it changes. */
  sample(ms, now) {
    if (this.start === null) this.start = now;
    this.renders += 1;
    if (ms > (this.interval + 0.5) * this.refreshMs) this.late += 1;
    const failing = this.trial && this.late >= this.trialLate;
    if (!failing && now - this.start < this.windowMs) return null;
    // A refresh step seen in the window: the display's (two steps or more when the page is
    // starved all window long, which only lengthens the interval that counts as on time).
    if (Number.isFinite(this.shortest)) this.refreshMs = this.shortest;
    const slow = failing || this.late > this.lateShare * this.renders;
    Object.assign(this, { start: now, renders: 0, late: 0, shortest: Infinity });
    const before = this.interval;
    if (slow && this.interval < this.maxInterval) {
      this.interval += 1;
      if (this.trial) this.hold = Math.min(2 * this.hold, this.maxHoldMs);
      this.holdUntil = now + this.hold;
      this.trial = false;
    } else if (!slow && this.interval > 1 && now >= this.holdUntil) {
      this.interval -= 1;
      this.trial = true;
    } else if (!slow && this.trial) {
      this.trial = false; // the shorter interval held a whole window
      this.hold = this.holdMs;
    }
    return this.interval === before ? null : this.interval;
  }
}
