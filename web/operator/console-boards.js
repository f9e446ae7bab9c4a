// The console's High-score boards panel: hide a nickname from every board (or show it again)
// and reset a board, each confirmed in a dialog first (the REST API of arena/http/boards.py with
// the operator's session cookie). The names on the boards come from `/kiosk`, as the kiosk gets
// them, so a hidden name leaves this list when it leaves the kiosk. Returns its close function.
import { io } from 'socket.io-client';

import { $, el, getJson, postJson } from '../shared/common.js';

const MAX_PLAYERS = 10;

/** Ask in the console's dialog; resolves true when the operator confirms. */
export function confirmInDialog(text, action) {
  const dialog = /** @type {HTMLDialogElement} */ ($('confirm'));
  $('confirm-text').textContent = text;
  $('confirm-ok').textContent = action;
  return new Promise((resolve) => {
    dialog.addEventListener('close', () => resolve(dialog.returnValue === 'ok'), { once: true });
    dialog.returnValue = '';
    dialog.showModal();
    $('confirm-cancel').focus(); // Enter on a stray key press cancels, it does not confirm
  });
}

export function openBoards() {
  let closed = false;
  const say = (text, ok) => {
    $('boards-result').textContent = text;
    $('boards-result').dataset.ok = String(ok);
  };

  for (let players = 1; players <= MAX_PLAYERS; players += 1) {
    $('reset-players').append(el('option', `${players} player${players === 1 ? '' : 's'}`, { value: String(players) }));
  }

  async function refresh() {
    const answer = await getJson('/api/operator/boards');
    if (closed) return;
    if (!answer.ok) { say(`boards unavailable: ${answer.body.error ?? `status ${answer.status}`}`, false); return; }
    const rows = answer.body.hidden.map((h) => el('tr', '', { 'data-nickname': h.nickname }, [
      el('td', h.nickname), el('td', new Date(h.hidden_at).toLocaleString()), el('td', h.hidden_by),
      el('td', '', {}, [button('Show again', () => change('show', { nickname: h.nickname },
        `Show “${h.nickname}” on the boards again?`, 'Show'))]),
    ]));
    if (!rows.length) rows.push(el('tr', '', {}, [el('td', 'no hidden nicknames', { colspan: '4' })]));
    $('hidden-names').querySelector('tbody').replaceChildren(...rows);
    $('board-log').replaceChildren(...answer.body.log.map((line) => el('li', logLine(line))));
  }

  function logLine(line) {
    const what = line.action === 'reset'
      ? `reset ${line.players == null ? 'every board' : `the ${line.players}-player board`}`
      : `${line.action === 'hide' ? 'hid' : 'showed again'} “${line.nickname}”`;
    return `${new Date(line.at).toLocaleString()}: ${what} (${line.by_whom})`;
  }

  function button(text, onClick) {
    const b = el('button', text, { type: 'button' });
    b.addEventListener('click', onClick);
    return b;
  }

  async function change(action, body, question, verb) {
    if (!(await confirmInDialog(question, verb)) || closed) return;
    const answer = await postJson(`/api/operator/boards/${action}`, body);
    if (closed) return;
    if (answer.ok) say(`${verb}: ${answer.body.changed ? 'done' : 'nothing to change'}`, true);
    else say(`${verb} refused: ${answer.body.error ?? `status ${answer.status}`}`, false);
    refresh();
  }

  const hide = (nickname) => change('hide', { nickname },
    `Hide “${nickname}” from every board? Its scores stay stored; you can show it again.`, 'Hide');

  $('hide-form').addEventListener('submit', (event) => {
    event.preventDefault();
    const nickname = /** @type {HTMLInputElement} */ ($('hide-name')).value.trim();
    if (nickname) hide(nickname);
  });
  $('reset-form').addEventListener('submit', (event) => {
    event.preventDefault();
    const value = /** @type {HTMLSelectElement} */ ($('reset-players')).value;
    const players = value ? Number(value) : null;
    const which = players == null ? 'every board' : `the ${players}-player board`;
    change('reset', { players }, `Reset ${which}? Every entry so far leaves it (games and statistics stay).`, 'Reset');
  });

  // The names on the boards, as the kiosk shows them.
  const kiosk = io('/kiosk', { transports: ['websocket'] });
  kiosk.on('scores', (message) => {
    const names = new Set();
    for (const board of Object.values(message?.boards ?? {})) {
      for (const row of [...(board.all ?? []), ...(board.today ?? [])]) names.add(row.nickname);
    }
    $('board-names').replaceChildren(...[...names].sort().map((name) => el('li', '', { 'data-nickname': name }, [
      el('span', name), button('Hide…', () => hide(name)),
    ])));
  });

  refresh();
  return () => {
    closed = true;
    kiosk.off();
    kiosk.disconnect();
  };
}
