// The replay page's pure parts (tested with node's test runner).

export function clock(seconds) {
  const s = Math.max(0, Math.floor(seconds));
  const m = Math.floor(s / 60);
  return `${m}:${String(s % 60).padStart(2, '0')}`;
}

// The map's bounds: what the robots covered so far, at least 2 x 1.2 m, with a margin.
export function poseBounds(list, margin = 0.2) {
  let b = { x_min: -1, y_min: -0.6, x_max: 1, y_max: 0.6 };
  for (const { x, y } of list) {
    b = {
      x_min: Math.min(b.x_min, x - margin),
      y_min: Math.min(b.y_min, y - margin),
      x_max: Math.max(b.x_max, x + margin),
      y_max: Math.max(b.y_max, y + margin),
    };
  }
  return b;
}
