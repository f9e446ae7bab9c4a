// The console's Floor map panel (arena.toml `[world] map_markers`): the mapped markers, the fit's
// residual and when it was made, and a button that maps the floor again
// (GET and POST /api/operator/floor-map, the operator's session). Polls every 2 s while shown;
// returns its close function.
import { $, el, getJson, postJson } from '../shared/common.js';

const POLL_MS = 2000;

/** @param {number} radians */
const degrees = (radians) => `${(radians * 180 / Math.PI).toFixed(1)}°`;

export function openFloorMap() {
  let closed = false;

  function render(data) {
    if (!data.enabled) return;
    $('floor-map-card').hidden = false;
    const map = data.map;
    const made = map ? `${map.markers.length} markers · ${map.residual_rms_px.toFixed(2)} px RMS · ${new Date(map.created).toLocaleString()}` : 'not mapped yet';
    $('floor-map-state').textContent = data.mapping ? `mapping… (${made})` : made;
    $('floor-map-error').textContent = data.error ?? '';
    /** @type {HTMLButtonElement} */ ($('floor-map-remap')).disabled = Boolean(data.mapping);
    $('floor-map-markers').replaceChildren(...(map?.markers ?? []).map((m) => el('tr', '', {}, [
      el('td', String(m.id)), el('td', m.x.toFixed(4)), el('td', m.y.toFixed(4)), el('td', degrees(m.yaw)), el('td', String(m.views)),
    ])));
  }

  async function poll() {
    const answer = await getJson('/api/operator/floor-map');
    if (closed) return;
    if (answer.ok) render(answer.body);
  }

  $('floor-map-remap').addEventListener('click', async () => {
    $('floor-map-error').textContent = '';
    const answer = await postJson('/api/operator/floor-map');
    if (closed) return;
    if (!answer.ok) $('floor-map-error').textContent = `refused: ${answer.body?.error ?? answer.status}`;
    poll();
  });
  poll();
  const timer = setInterval(poll, POLL_MS);
  return () => {
    closed = true;
    clearInterval(timer);
  };
}
