// The high-score kiosk (/highscores): `/kiosk` pushes {boards, statistics} on connect and within a
// second of every stored or registered game; the page cycles through the player counts that have
// scores, and jumps to the board of a new score. Nicknames go in as textContent only.
import { io } from 'socket.io-client';

import { $, el, getJson } from '../shared/common.js';
import { figure, nextBoard } from '../shared/logic.js';

const CYCLE_MS = 10_000;
let boards = {};
let current = null;
let seen = null; // score ids shown so far (null before the first push)
let fresh = new Set();
let timer = null;

function fill(list, rows) {
  const items = rows.map((row) => {
    const item = el('li', '', { 'data-id': String(row.id) }, [
      el('span', row.nickname, { class: 'name' }),
      el('span', row.score, { class: 'points' }),
    ]);
    if (fresh.has(row.id)) item.classList.add('new');
    return item;
  });
  if (!items.length) items.push(el('li', 'No scores today yet', { class: 'none' }));
  list.replaceChildren(...items);
}

function show(players) {
  current = players;
  const board = boards[String(players)];
  $('boards').hidden = !board;
  $('empty').hidden = Boolean(board);
  $('players-title').textContent = board ? `${players} player${players === 1 ? '' : 's'}` : '';
  if (!board) return;
  fill($('today'), board.today ?? []);
  fill($('all'), board.all ?? []);
  document.body.dataset.players = String(players);
}

function schedule() {
  clearTimeout(timer);
  timer = setTimeout(() => {
    fresh = new Set();
    show(nextBoard(boards, current));
    schedule();
  }, CYCLE_MS);
}

function statistics(stats) {
  $('games').textContent = figure(stats?.games_played);
  $('avg-round').textContent = figure(stats?.average_round, 1);
  $('best-round').textContent = figure(stats?.highest_round);
  $('avg-score').textContent = figure(stats?.average_score, 0);
  $('best-score').textContent = figure(stats?.highest_score);
}

function onScores(message) {
  if (message?.error) {
    $('link').dataset.state = 'error';
    $('link').textContent = message.error;
    return;
  }
  $('link').dataset.state = 'connected';
  boards = message?.boards ?? {};
  statistics(message?.statistics);
  // A score not seen before: show its board now, marked, and restart the cycle from there.
  const ids = new Map();
  for (const [players, board] of Object.entries(boards)) {
    for (const row of [...(board.today ?? []), ...(board.all ?? [])]) ids.set(row.id, Number(players));
  }
  const newest = seen ? [...ids.keys()].filter((id) => !seen.has(id)) : [];
  seen = new Set(ids.keys());
  fresh = new Set(newest);
  const target = newest.length ? ids.get(newest[newest.length - 1]) : null;
  show(target ?? (boards[String(current)] ? current : nextBoard(boards, null)));
  schedule();
  document.body.dataset.pushes = String(Number(document.body.dataset.pushes ?? 0) + 1);
}

// Where phones join: the address as text beside its QR code (the image's own request).
async function showJoin() {
  const answer = await getJson('/api/join');
  if (!answer.ok || typeof answer.body.url !== 'string') return;
  $('join-url').textContent = answer.body.url.replace(/\/$/, '');
  $('join').hidden = false;
  document.body.dataset.join = answer.body.url;
}

const socket = io('/kiosk', { transports: ['websocket'] });
socket.on('scores', onScores);
socket.on('connect', () => { $('link').dataset.state = 'connected'; });
socket.on('disconnect', () => {
  $('link').dataset.state = 'offline';
  $('link').textContent = 'reconnecting…';
});
show(null);
showJoin();
