// Pure HUD logic: arrows to zombies outside the view, the direction of a hit, the minimap's
// transform and the connection state in words. No DOM; tested with `node --test web/test/`.

/** Signed angle in (-pi, pi]. */
function wrap(angle) {
  let a = angle % (2 * Math.PI);
  if (a > Math.PI) a -= 2 * Math.PI;
  if (a <= -Math.PI) a += 2 * Math.PI;
  return a;
}

/** Bearing of a world point from a robot pose, relative to its heading: > 0 left, in (-pi, pi]. */
export function bearing(robot, point) {
  return wrap(Math.atan2(point.y - robot.y, point.x - robot.x) - robot.yaw);
}

/** The side of the view a bearing (radians from the heading, counter-clockwise) is on. */
export function sideOf(b) {
  const quarter = Math.PI / 4;
  const a = Math.abs(wrap(b));
  if (a >= 3 * quarter) return 'behind';
  if (a <= quarter) return 'front';
  return wrap(b) > 0 ? 'left' : 'right';
}

/** Where a hit came from, relative to the robot's heading, in words and as a bearing. */
export function hitDirection(robot, source) {
  const b = bearing(robot, source);
  return { bearing: b, side: sideOf(b) };
}

/**
 * Arrows for zombies outside the camera's horizontal view: [{side: 'left'|'right', bearing,
 * distance, id}], nearest first. `halfFov`: half the view's horizontal field of view (rad).
 */
export function offscreenArrows(robot, zombies, halfFov, limit = 8) {
  const out = [];
  for (const z of zombies) {
    if (z.state === 'dead') continue;
    const b = bearing(robot, z);
    if (Math.abs(b) <= halfFov) continue;
    out.push({
      id: z.id,
      side: b > 0 ? 'left' : 'right',
      bearing: b,
      distance: Math.hypot(z.x - robot.x, z.y - robot.y),
    });
  }
  out.sort((a, b) => a.distance - b.distance);
  return out.slice(0, limit);
}

/** Half the horizontal field of view of a pinhole view {fx, cx, width}: the wider side. */
export function halfFovOf(view) {
  return Math.max(Math.atan2(view.cx + 0.5, view.fx), Math.atan2(view.width - 0.5 - view.cx, view.fx));
}

/**
 * The minimap: world bounds {x_min, y_min, x_max, y_max} fitted into a w x h canvas with a margin,
 * +y up. Returns {scale, toMap(x, y) -> [u, v]}.
 */
export function minimapTransform(bounds, w, h, margin = 6) {
  const bw = bounds.x_max - bounds.x_min;
  const bh = bounds.y_max - bounds.y_min;
  const scale = Math.min((w - 2 * margin) / bw, (h - 2 * margin) / bh);
  const ox = (w - scale * bw) / 2;
  const oy = (h - scale * bh) / 2;
  return {
    scale,
    toMap: (x, y) => [ox + (x - bounds.x_min) * scale, h - oy - (y - bounds.y_min) * scale],
  };
}

const BACK_SHOWN_MS = 3000; // how long "Robot camera back" stays up

/**
 * The robot camera's state after one of the relay's `video {status, reason, hint}` messages
 * (status: connecting, streaming, offline, no camera; `hint`: the reason in plain words):
 * {status, reason, hint, lost, backAt}. `lost`: it went offline and has not streamed since;
 * `backAt`: when (ms, `now`'s clock) it streamed again.
 * @param {{lost?: boolean, backAt?: number | null, reason?: string, hint?: string} | null} previous
 * @param {Partial<import('../shared/wire.js').VideoStatus>} [message]
 * @param {number} [now]
 */
export function videoUpdate(previous, { status, reason = '', hint = '' } = {}, now = 0) {
  const wasLost = previous?.lost === true;
  const lost = status === 'offline' || (wasLost && status !== 'streaming');
  const backAt = status === 'streaming' && wasLost ? now : lost ? null : previous?.backAt ?? null;
  const kept = lost && !reason; // a reconnect attempt says no more: the last reason stays
  const why = kept ? previous?.reason ?? '' : String(reason ?? '');
  const words = kept ? previous?.hint ?? '' : String(hint ?? '');
  return { status: String(status), reason: why, hint: words, lost, backAt };
}

/** The robot camera's state in words at `now` ('' when there is nothing to say). */
export function videoText(video, now = 0) {
  if (!video) return '';
  if (video.status === 'no camera') return 'Your robot has no camera';
  if (video.lost) return 'Robot camera lost: reconnecting…';
  if (video.backAt !== null && now - video.backAt < BACK_SHOWN_MS) return 'Robot camera back';
  return '';
}

/**
 * Why the camera was lost, in the relay's plain words (at most `max` characters), else ''. The
 * raw reason (an exception's text) is the operator's: the console shows it.
 */
export function videoDetail(video, max = 80) {
  if (!video?.lost || !video.hint) return '';
  return video.hint.length > max ? `${video.hint.slice(0, max - 1)}…` : video.hint;
}

/**
 * The connection line in words: {socket: 'connecting'|'connected'|'reconnecting'|'offline',
 * frozen: reason or null, camera: videoText's words, videoAgeMs} -> text ('' when all is well).
 */
export function connectionText({ socket, frozen = null, camera = '', videoAgeMs = 0, attempt = 0, reason = '' }) {
  if (socket === 'connecting') return 'Connecting to the arena…';
  if (socket === 'reconnecting') return `Connection lost, reconnecting (attempt ${attempt})…`;
  if (socket === 'offline') return `Disconnected from the arena${reason ? `: ${reason}` : ''}`;
  if (frozen) return `Frozen: ${frozen}`;
  if (camera) return camera;
  if (videoAgeMs > 1000) return `No video for ${(videoAgeMs / 1000).toFixed(0)} s`;
  return '';
}

/** "video 85 ms · input 40 ms" (either may be unknown). */
export function latencyText(videoMs, inputMs) {
  const part = (name, ms) => `${name} ${Number.isFinite(ms) ? Math.round(ms) : '–'} ms`;
  return `${part('video', videoMs)} · ${part('input', inputMs)}`;
}
