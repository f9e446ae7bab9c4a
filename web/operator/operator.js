// The operator page: a login form until signed in (the session is an HttpOnly cookie), then the
// console. Signed out, the console's DOM is removed and its sockets closed: nothing stays on screen.
import { $, getJson, postJson } from '../shared/common.js';
import { openConsole } from './console.js';
import { noteInsecureContext } from '../shared/secure.js';

noteInsecureContext({ page: 'operator' });

let closeConsole = null;

const show = (id, visible) => { $(id).hidden = !visible; };

async function refresh() {
  const { body: state } = await getJson('/api/operator/session');
  const operator = Boolean(state.enabled && state.operator);
  show('no-password', !state.enabled);
  show('login', Boolean(state.enabled) && !operator);
  show('console', operator);
  show('logout', operator);
  if (operator && !closeConsole) {
    const root = $('console');
    root.replaceChildren(/** @type {HTMLTemplateElement} */ ($('console-template')).content.cloneNode(true));
    closeConsole = openConsole(root, { onRefused: refresh });
  } else if (!operator && closeConsole) {
    closeConsole();
    closeConsole = null;
    $('console').replaceChildren();
    $('game-state').textContent = '';
    $('socket-status').textContent = '–';
  }
  document.body.dataset.ready = 'true';
}

$('login').addEventListener('submit', async (event) => {
  event.preventDefault();
  const field = /** @type {HTMLInputElement} */ ($('password'));
  const answer = await postJson('/api/operator/login', { password: field.value });
  field.value = '';
  $('login-error').textContent = answer.ok ? '' : answer.body.error ?? `refused (${answer.status})`;
  await refresh();
});

$('logout').addEventListener('click', async () => {
  await postJson('/api/operator/logout');
  await refresh();
});

refresh();
