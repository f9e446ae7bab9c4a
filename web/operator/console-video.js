// The console's robot video: one robot's own camera through the video relay (`watch {robot}` and
// `unwatch {robot}` on /operator; the relay sends `frame` (header, JPEG bytes: acked once drawn),
// `camera_info` and `video {robot, status, reason}`), drawn on a canvas with the frame's stamped
// pose and its latency. Choosing another robot switches (the last one is unwatched), Stop unwatches,
// and so does closing the console (its socket disconnects). Returns {robots(names), close()}.
import { $, el } from '../shared/common.js';
import { videoCaption, videoStatusText } from '../shared/logic.js';

export function openVideo(socket) {
  const canvas = /** @type {HTMLCanvasElement} */ ($('video'));
  const ctx = canvas.getContext('2d');
  const stats = { frames: 0, bad: 0, robot: null, header: null }; // read by the browser tests
  let robot = null; // the robot watched now
  let pending = null; // the newest frame not drawn yet: {header, bytes, ack, arrival}
  let drawing = false;
  let closed = false;

  const say = (text) => { $('video-status').textContent = text; };

  function show(name) {
    robot = name;
    stats.robot = name;
    stats.frames = 0;
    stats.header = null;
    $('video-card').dataset.watching = name ?? '';
    $('video-caption').textContent = '';
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    /** @type {HTMLButtonElement} */ ($('video-stop')).disabled = name === null;
  }

  function watch(name) {
    if (closed || name === robot) return;
    unwatch();
    if (!name) return;
    show(name);
    say(`Connecting to ${name}'s camera…`);
    socket.emit('watch', { robot: name }, (reply) => {
      if (!closed && !reply?.ok) say(`Watch refused: ${reply?.error ?? 'no answer'}`);
    });
  }

  function unwatch() {
    if (robot !== null && socket.connected) socket.emit('unwatch', { robot }, () => {});
    pending?.ack?.();
    pending = null;
    show(null);
    say('Not watching: choose a robot.');
  }

  async function drawPending() {
    drawing = true;
    while (pending && !closed) {
      const { header, bytes, ack, arrival } = pending;
      pending = null;
      try {
        const bitmap = await createImageBitmap(new Blob([bytes], { type: 'image/jpeg' }));
        if (!closed && header.robot === robot) {
          if (canvas.width !== bitmap.width || canvas.height !== bitmap.height) {
            canvas.width = bitmap.width;
            canvas.height = bitmap.height;
          }
          ctx.drawImage(bitmap, 0, 0);
          stats.frames += 1;
          stats.header = header;
          $('video-caption').textContent = videoCaption(header, performance.now() - arrival);
        }
        bitmap.close();
      } catch {
        stats.bad += 1; // not a JPEG the browser can read: the next frame may be
      }
      ack?.(); // the relay sends the next frame once this one is drawn
    }
    drawing = false;
  }

  socket.on('frame', (header, bytes, ack) => {
    if (closed || header?.robot !== robot || !(bytes instanceof ArrayBuffer)) {
      if (typeof ack === 'function') ack();
      return;
    }
    pending?.ack?.(); // replaced by a newer one before it was drawn
    pending = { header, bytes, ack: typeof ack === 'function' ? ack : null, arrival: performance.now() };
    if (!drawing) drawPending();
  });
  socket.on('video', (message) => {
    if (!closed && message?.robot === robot) say(videoStatusText(message));
  });
  socket.on('camera_info', (info) => {
    if (closed || info?.robot !== robot) return;
    $('video-size').textContent = `${info.width}x${info.height}${info.intrinsics ? '' : ' (not calibrated)'}`;
  });
  socket.on('connect', () => {
    // A new connection watches nothing on the server: ask again for the robot on screen.
    if (robot !== null) socket.emit('watch', { robot }, () => {});
  });

  const select = /** @type {HTMLSelectElement} */ ($('video-robot'));
  select.addEventListener('change', () => watch(select.value || null));
  $('video-stop').addEventListener('click', () => {
    unwatch();
    select.value = '';
  });
  unwatch();
  window.arenaVideo = stats;

  return {
    /** The configured robots, for the chooser. */
    robots(names) {
      for (const name of names) {
        if (![...select.options].some((o) => o.value === name)) select.append(el('option', name, { value: name }));
      }
    },
    watch,
    close() {
      unwatch();
      closed = true;
      delete window.arenaVideo;
    },
  };
}
