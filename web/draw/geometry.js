// Pure geometry of the drawing page: world metres <-> canvas pixels, stroke thinning, paper checks.

// A view that fits the world rectangle `box` [x0, y0, x1, y1] into a canvas of width x height
// pixels, keeping the aspect ratio and centring; world y points up, canvas y down.
export function makeView(box, width, height, margin = 10) {
  const [x0, y0, x1, y1] = box;
  const scale = Math.min((width - 2 * margin) / (x1 - x0), (height - 2 * margin) / (y1 - y0));
  const left = (width - (x1 - x0) * scale) / 2;
  const top = (height - (y1 - y0) * scale) / 2;
  return {
    scale,
    toCanvas: (x, y) => [left + (x - x0) * scale, top + (y1 - y) * scale],
    toWorld: (px, py) => [x0 + (px - left) / scale, y1 - (py - top) / scale],
  };
}

// Canvas size (pixels) for `box` at most maxWidth wide and maxHeight high.
export function canvasSize(box, maxWidth, maxHeight) {
  const aspect = (box[2] - box[0]) / (box[3] - box[1]);
  const width = Math.min(maxWidth, maxHeight * aspect);
  return [Math.round(width), Math.round(width / aspect)];
}

// Append a point to a stroke only when it is at least `step` metres from the last one kept.
export function addPoint(stroke, point, step = 0.005) {
  const last = stroke[stroke.length - 1];
  if (!last || Math.hypot(point[0] - last[0], point[1] - last[1]) >= step) {
    stroke.push([round(point[0]), round(point[1])]);
  }
  return stroke;
}

// Whether a point lies on the paper [x0, y0, x1, y1] (edges included).
export function onPaper(paper, [x, y]) {
  return x >= paper[0] && x <= paper[2] && y >= paper[1] && y <= paper[3];
}

// How many points of the strokes lie beyond the paper (the server clips them there).
export function pointsOffPaper(strokes, paper) {
  return strokes.reduce((n, s) => n + s.filter((p) => !onPaper(paper, p)).length, 0);
}

// Strokes worth sending: at least two points.
export function drawable(strokes) {
  return strokes.filter((s) => s.length >= 2);
}

function round(v) {
  return Math.round(v * 10000) / 10000;
}
