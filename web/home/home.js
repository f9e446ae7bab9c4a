// Home (/): the game's state, Start (claims a robot for this browser), the ready step, then /play.
import { $, getJson, postJson } from '../shared/common.js';
import { homeView } from '../shared/logic.js';
import { noteInsecureContext } from '../shared/secure.js';

noteInsecureContext();

let refusal = '';
let game = null;
let me = null;

function render() {
  const view = homeView(game, me, refusal);
  $('game-title').textContent = view.title;
  $('game-detail').textContent = view.detail;
  $('message').textContent = view.message;
  $('start').hidden = !view.start.shown;
  /** @type {HTMLButtonElement} */ ($('start')).disabled = !view.start.enabled;
  $('ready-step').hidden = !view.seat;
  $('register-card').hidden = !view.register;
  if (view.register) $('last-score').textContent = String(view.register.score);
  document.body.dataset.state = game?.state ?? 'none';
}

async function refresh() {
  const [g, p] = await Promise.all([getJson('/api/game'), getJson('/api/player')]);
  game = g.ok ? g.body : null;
  if (p.ok) me = p.body;
  if (!g.ok && g.status === 503 && g.body.error) $('game-detail').textContent = g.body.error;
  render();
}

$('start').addEventListener('click', async () => {
  /** @type {HTMLButtonElement} */ ($('start')).disabled = true;
  const answer = await postJson('/api/start');
  refusal = answer.ok ? '' : answer.body.error ?? `refused (${answer.status})`;
  await refresh();
});

// The ready step: the player page says ready as soon as it is connected to the game.
$('ready').addEventListener('click', () => location.assign(me?.seat?.play ?? '/play'));

$('leave').addEventListener('click', async () => {
  await postJson('/api/leave');
  refusal = '';
  await refresh();
});

refresh().then(() => { document.body.dataset.ready = 'true'; });
setInterval(refresh, 1000);
