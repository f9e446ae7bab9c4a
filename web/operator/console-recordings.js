// The console's Recordings panel: the MCAP files `arena serve` writes with [recording] dir, newest
// first, each a download link (GET /api/recordings, the operator's session). Polls every 5 s;
// returns its close function.
import { $, el, getJson } from '../shared/common.js';
import { byteSize } from '../shared/logic.js';

const POLL_MS = 5000;

export function openRecordings() {
  let closed = false;

  function render(data) {
    $('recordings-card').hidden = false;
    if (!data.recording) {
      $('recordings-state').textContent = 'off: add [recording] dir to arena.toml to record';
      $('recordings').replaceChildren();
      return;
    }
    const dropped = data.dropped ? ` · ${data.dropped} messages dropped` : '';
    $('recordings-state').textContent = `${data.written} messages written${dropped}`;
    $('recordings').replaceChildren(...data.files.map((f) => el('li', '', {}, [
      el('a', f.name, { href: `/api/recordings/${encodeURIComponent(f.name)}`, download: f.name }),
      el('span', ` ${byteSize(f.size)}${f.name === data.current ? ' · recording now' : ''}`, { class: 'detail' }),
    ])));
  }

  async function poll() {
    const answer = await getJson('/api/recordings');
    if (closed) return;
    if (answer.ok) render(answer.body);
    else $('recordings-state').textContent = answer.status ? `unavailable (${answer.status})` : 'server unreachable';
  }

  poll();
  const timer = setInterval(poll, POLL_MS);
  return () => {
    closed = true;
    clearInterval(timer);
  };
}
