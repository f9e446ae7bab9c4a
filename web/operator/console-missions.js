// The console's Missions panel: the loaded mission, each agent's progress and ready state, who
// holds the start; upload a mission file, start, pause, resume, abort (the REST API of
// arena/missions/routes.py, the operator's session cookie). Polls `/api/missions` every second;
// returns its close function.
import { $, el, getJson } from '../shared/common.js';

const POLL_MS = 1000;

export function openMissions() {
  let closed = false;

  function say(text, ok) {
    const said = $('mission-result');
    said.textContent = text;
    said.dataset.ok = String(ok);
  }

  function render(data) {
    $('mission-state').textContent = data.reason ? `${data.state}: ${data.reason}` : data.state;
    $('mission-state').dataset.state = data.state;
    const mission = data.mission;
    $('mission-loaded').textContent = mission
      ? `${mission.source}${mission.timed ? ' (timed)' : ''} · ${mission.agents.length} agents`
      : 'no mission loaded';
    const driven = new Map((data.robots ?? []).map((r) => [String(r.agent_id ?? r.robot), r]));
    const agents = mission ? mission.agents.map((a) => ({ ...a, run: driven.get(String(a.agent_id)) })) : [];
    for (const [id, run] of driven) {
      if (!agents.some((a) => String(a.agent_id) === id)) agents.push({ agent_id: id, robot: run.robot, ready: run.ready, run });
    }
    const holding = new Set(data.holding_start ?? []);
    const rows = agents.map((a) => el('tr', '', { 'data-agent': String(a.agent_id) }, [
      el('td', String(a.agent_id)),
      el('td', a.robot ?? '–'),
      el('td', (a.run?.ready ?? a.ready) ? 'ready' : 'not ready', { class: (a.run?.ready ?? a.ready) ? 'ok' : 'wait' }),
      el('td', a.run ? a.run.status : '–'),
      el('td', a.run ? `${Math.round(a.run.progress * 100)} %` : '–'),
      el('td', a.run ? `${a.run.job}/${a.run.jobs}` : '–'),
      el('td', holding.has(a.robot) ? 'holding the start' : ''),
    ]));
    $('mission-agents').querySelector('tbody').replaceChildren(...rows);
    $('mission-holding').textContent = holding.size
      ? `The start waits for ${[...holding].map((r) => r ?? 'a microcontroller agent').join(', ')}.`
      : '';
    const last = data.last_run;
    $('mission-last').textContent = last ? `Last run ${last.name}: ${last.outcome}` : '';
    const busy = data.state === 'running' || data.state === 'paused';
    /** @type {HTMLButtonElement} */ ($('mission-start')).disabled = busy || !mission;
    /** @type {HTMLButtonElement} */ ($('mission-pause')).disabled = data.state !== 'running';
    /** @type {HTMLButtonElement} */ ($('mission-resume')).disabled = data.state !== 'paused';
    /** @type {HTMLButtonElement} */ ($('mission-abort')).disabled = !busy;
    /** @type {HTMLButtonElement} */ ($('mission-upload')).disabled = busy;
  }

  async function poll() {
    const answer = await getJson('/api/missions');
    if (closed) return;
    if (answer.ok) render(answer.body);
    else $('mission-state').textContent = answer.status ? `unavailable (${answer.status})` : 'server unreachable';
  }

  async function post(path, body, verb) {
    say(`${verb}…`, true);
    let response;
    try {
      response = await fetch(path, { method: 'POST', body, cache: 'no-store' });
    } catch {
      if (!closed) say(`${verb} failed: server unreachable`, false);
      return null;
    }
    const data = await response.json().catch(() => ({}));
    if (closed) return null;
    say(response.ok ? `${verb}: done` : `${verb} refused: ${data.error ?? `status ${response.status}`}`, response.ok);
    poll();
    return response.ok ? data : null;
  }

  $('mission-form').addEventListener('submit', async (event) => {
    event.preventDefault();
    const file = /** @type {HTMLInputElement} */ ($('mission-file')).files[0];
    if (!file) { say('choose a mission file (.csv, .json or .xlsx) first', false); return; }
    const loaded = await post(`/api/missions?name=${encodeURIComponent(file.name)}`, file, `upload ${file.name}`);
    if (loaded) say(`loaded ${loaded.loaded}: ${Object.keys(loaded.points).length} agents`, true);
  });
  for (const action of ['start', 'pause', 'resume', 'abort']) {
    $(`mission-${action}`).addEventListener('click', () => post(`/api/missions/${action}`, undefined, action));
  }

  // Each drawing robot's own link (its draw_token in the fragment): open it on the robot's
  // touchscreen or a phone beside it to draw, start and quit that robot alone.
  async function drawLinks() {
    const answer = await getJson('/api/draw/links');
    if (closed || !answer.ok) return;
    const rows = Object.entries(answer.body.links).map(([robot, path]) => {
      const href = new URL(path, window.location.origin).href;
      const qr = el('img', '', {
        class: 'draw-qr', src: `/api/draw/links/${encodeURIComponent(robot)}.svg`, alt: `QR code of ${robot}'s drawing link`,
      });
      return el('li', '', { 'data-robot': robot }, [el('span', `${robot}: `), el('a', href, { href }), qr]);
    });
    $('draw-links-card').hidden = !rows.length;
    $('draw-links').replaceChildren(...rows);
  }

  const timer = setInterval(poll, POLL_MS);
  poll();
  drawLinks();
  return () => {
    closed = true;
    clearInterval(timer);
  };
}
