// Frame-time and latency statistics of the player page, in fixed-size rings (no allocation per
// frame). Read by the latency line of the HUD and by bench/browser.py.

export class Ring {
  constructor(capacity = 4096) {
    this.values = new Float64Array(capacity);
    this.n = 0; // values ever pushed
  }

  push(value) {
    this.values[this.n % this.values.length] = value;
    this.n += 1;
  }

  /** The held values (the newest `capacity`), sorted ascending. */
  sorted() {
    const count = Math.min(this.n, this.values.length);
    return Float64Array.from(this.values.subarray(0, count)).sort();
  }

  /** The newest `count` values (fewer while fewer were pushed), sorted ascending. */
  newest(count) {
    const k = Math.min(count, this.n, this.values.length);
    const out = new Float64Array(k);
    for (let i = 0; i < k; i += 1) out[i] = this.values[(this.n - 1 - i) % this.values.length];
    return out.sort();
  }

  clear() {
    this.n = 0;
  }
}

/** The p-th percentile (0..100) of ascending `sorted` values, linearly interpolated; NaN if empty. */
export function percentile(sorted, p) {
  if (sorted.length === 0) return Number.NaN;
  const rank = (p / 100) * (sorted.length - 1);
  const lo = Math.floor(rank);
  const hi = Math.min(lo + 1, sorted.length - 1);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * (rank - lo);
}

function spread(ring) {
  const sorted = ring.sorted();
  return { p50: percentile(sorted, 50), p99: percentile(sorted, 99) };
}

export class FrameStats {
  constructor(capacity = 4096) {
    this.frameMs = new Ring(capacity);
    this.arrivalMs = new Ring(capacity);
    this.decodeMs = new Ring(capacity);
    this.nextFrameMs = new Ring(capacity);
    // Where a frame's time goes after its decode: waiting for the animation frame that draws it,
    // the draw call (upload and render, on the main thread) and WebGL finishing it.
    this.stages = { wait: new Ring(capacity), draw: new Ring(capacity), gpu: new Ring(capacity) };
    this.badFrames = 0;
    this.unposed = 0; // frames drawn without a pose of their own (the server had no track)
    this.held = 0; // frames without a pose not drawn: a posed one came within a second before
  }

  frame(ms) {
    this.frameMs.push(ms);
  }

  decoded(ms) {
    this.decodeMs.push(ms);
  }

  /** The median arrival-to-screen time of the newest `count` video frames (NaN before one). */
  recentArrivalMs(count = 30) {
    return percentile(this.arrivalMs.newest(count), 50);
  }

  arrivalToScreen(ms) {
    this.arrivalMs.push(ms);
  }

  arrivalToNextFrame(ms) {
    this.nextFrameMs.push(ms);
  }

  stage(name, ms) {
    this.stages[name].push(ms);
  }

  reset() {
    this.frameMs.clear();
    this.arrivalMs.clear();
    this.decodeMs.clear();
    this.nextFrameMs.clear();
    for (const ring of Object.values(this.stages)) ring.clear();
    this.badFrames = 0;
    this.unposed = 0;
    this.held = 0;
  }

  /**
   * {fps, frame_ms, arrival_to_screen_ms, arrival_to_next_frame_ms, arrival_to_decoded_ms,
   * stages_ms: {wait, draw, gpu}, frames, video_frames, bad_frames, unposed_frames, held_frames},
   * and with the display's `refreshMs`, frames_over_two_refreshes: the frames below 30 fps on a
   * 60 Hz display (half a refresh of slack for the clock).
   */
  summary(refreshMs = null) {
    const frames = this.frameMs.sorted();
    const firstLong = refreshMs ? frames.findIndex((ms) => ms > 2.5 * refreshMs) : -1;
    const arrivals = this.arrivalMs.sorted();
    const decodes = this.decodeMs.sorted();
    // A low fps percentile is a high frame-time percentile: fps p5 = 1000 / frame-time p95.
    return {
      fps: { p5: 1000 / percentile(frames, 95), p50: 1000 / percentile(frames, 50) },
      frame_ms: { p50: percentile(frames, 50), p99: percentile(frames, 99) },
      arrival_to_screen_ms: { p50: percentile(arrivals, 50), p99: percentile(arrivals, 99) },
      arrival_to_next_frame_ms: spread(this.nextFrameMs),
      arrival_to_decoded_ms: { p50: percentile(decodes, 50), p99: percentile(decodes, 99) },
      stages_ms: Object.fromEntries(Object.entries(this.stages).map(([k, r]) => [k, spread(r)])),
      frames: frames.length,
      video_frames: arrivals.length,
      bad_frames: this.badFrames,
      unposed_frames: this.unposed,
      held_frames: this.held,
      ...(refreshMs ? { frames_over_two_refreshes: firstLong < 0 ? 0 : frames.length - firstLong } : {}),
    };
  }
}
