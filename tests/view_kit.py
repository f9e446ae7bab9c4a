"""Reading back what the player view drew: its WebGL drawing buffer, in the task that drew a new
video frame (the buffer is gone once the frame is presented), with the pose stamped on that frame.
Optionally the same frame is drawn again with the video alone and with the video and the floor
markers alone, so a test compares the painted video and the overlay of one and the same frame."""

from __future__ import annotations

import base64
from dataclasses import dataclass
from typing import Any

import numpy as np

_GRAB = """([path, layers, timeoutMs, part]) => new Promise((resolve, reject) => {
  const view = path.split('.').reduce((o, key) => o[key], window);
  const gl = view.renderer.getContext();
  const previous = view.onFrameDrawn;
  const box = () => {
    const W = gl.drawingBufferWidth, H = gl.drawingBufferHeight;
    const [x0, y0, x1, y1] = part;  // shares of the width and height, y from the top
    const x = Math.round(x0 * W), w = Math.round(x1 * W) - x;
    const y = Math.round((1 - y1) * H), h = Math.round((1 - y0) * H) - y;
    return [x, y, w, h];
  };
  const read = () => {
    const [x, y, w, h] = box();
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(x, y, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    let text = '';
    for (let i = 0; i < px.length; i += 0x8000) {
      text += String.fromCharCode.apply(null, px.subarray(i, i + 0x8000));
    }
    return btoa(text);
  };
  const renderWith = (worldShown, only) => {
    view.zombies.group.visible = false;
    view.world.group.visible = worldShown;
    for (const child of view.world.group.children) child.visible = !only || child === only;
    view.renderer.render(view.scene, view.camera);
    return read();
  };
  const unposed = view.stats.unposed;  // frames drawn with the last pose: the server had none
  const timer = setTimeout(() => {
    view.onFrameDrawn = previous;
    reject(new Error(`no new video frame drawn within ${timeoutMs} ms`));
  }, timeoutMs);
  view.onFrameDrawn = (pose) => {
    view.onFrameDrawn = previous;
    clearTimeout(timer);
    previous?.(pose);
    const [x, y, width, height] = box();
    const top = gl.drawingBufferHeight - y - height;
    const own = view.stats.unposed === unposed;
    const out = { x, y: top, width, height, pose, own, drawn: read() };
    if (layers) {
      const kept = [view.zombies.group, view.world.group, ...view.world.group.children]
        .map((o) => [o, o.visible]);
      out.video = renderWith(false, null);
      out.markers = renderWith(true, view.world.markers);
      for (const [o, visible] of kept) o.visible = visible;
      view.renderer.render(view.scene, view.camera);
    }
    resolve(out);
  };
})"""


@dataclass(frozen=True)
class Grab:
    """One drawn frame as BGR images (top row first) and the pose stamped on it."""

    pose: dict[str, float]
    own_pose: bool  # the pose was stamped on this frame (not the last one's, kept)
    origin: tuple[int, int]  # the view pixel of the images' top-left corner (`part`)
    drawn: np.ndarray  # what was on screen: video and overlay
    video: np.ndarray | None  # the same frame, the video alone
    markers: np.ndarray | None  # the same frame, the video and the floor markers alone


def _image(data: str, width: int, height: int) -> np.ndarray:
    rgba = np.frombuffer(base64.b64decode(data), np.uint8).reshape(height, width, 4)
    return np.ascontiguousarray(rgba[::-1, :, 2::-1])  # GL rows are bottom-up; RGB -> BGR


async def grab_view(
    page: Any,
    view: str = "arenaPlayer.player.view",
    layers: bool = False,
    timeout_ms: int = 10_000,
    part: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
) -> Grab:
    """The next video frame the view at `view` (a path from `window`) draws; `part`: only the
    box (x0, y0, x1, y1) in shares of the drawing buffer's width and height, from the top left."""
    out = await page.evaluate(_GRAB, [view, layers, timeout_ms, list(part)])
    w, h = out["width"], out["height"]
    return Grab(
        out["pose"],
        out["own"],
        (out["x"], out["y"]),
        _image(out["drawn"], w, h),
        _image(out["video"], w, h) if layers else None,
        _image(out["markers"], w, h) if layers else None,
    )


async def hold_full_resolution(page: Any, view: str = "arenaPlayer.player.view") -> None:
    """Turn the view's dynamic resolution off (back at full size): pixel tests measure pixels."""
    await page.evaluate(
        "path => { const v = path.split('.').reduce((o, k) => o[k], window);"
        " v.governor = null; v.renderer.setPixelRatio(v.pixelRatio); }",
        view,
    )
