// Register (/register): the last game's score and a nickname for the board; one per game. Submit
// puts it on the board and goes home; Back tells the server the score is declined and goes home.
import { $, getJson, postJson } from '../shared/common.js';
import { checkNickname } from '../shared/logic.js';
import { noteInsecureContext } from '../shared/secure.js';

noteInsecureContext();

function registered(nickname) {
  $('register').hidden = true;
  $('done').hidden = false;
  $('done').textContent = nickname ? `${nickname} is on the board.` : 'This game is already on the board.';
}

async function load() {
  const { ok, body } = await getJson('/api/player');
  const last = ok ? body.last_game : null;
  $('no-game').hidden = Boolean(last);
  if (!last) return;
  $('score').textContent = String(last.score);
  $('rounds').textContent = `Reached round ${last.rounds_reached}`;
  if (last.registered) registered('');
  else $('register').hidden = false;
}

$('register').addEventListener('submit', async (event) => {
  event.preventDefault();
  const checked = checkNickname(/** @type {HTMLInputElement} */ ($('nickname')).value);
  if (checked.error) {
    $('error').textContent = checked.error;
    return;
  }
  /** @type {HTMLButtonElement} */ ($('submit')).disabled = true;
  const answer = await postJson('/api/register', { nickname: checked.nickname });
  /** @type {HTMLButtonElement} */ ($('submit')).disabled = false;
  if (answer.ok) {
    registered(answer.body.nickname);
    window.location.assign('/');
  } else {
    $('error').textContent = answer.body.error ?? `refused (${answer.status})`;
  }
});

$('nickname').addEventListener('input', () => { $('error').textContent = ''; });
$('back').addEventListener('click', async () => {
  /** @type {HTMLButtonElement} */ ($('back')).disabled = true;
  if (!$('register').hidden) await postJson('/api/register/decline', {}); // no game: nothing to say
  window.location.assign('/');
});
load().then(() => { document.body.dataset.ready = 'true'; });
