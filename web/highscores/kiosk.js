// The high-score kiosk (/highscores): `/kiosk` pushes {boards, statistics} on connect and within a
// second of every stored or registered game. The 1- and 2-player boards stand side by side, each
// with today's and the all-time list; other player counts with scores follow two at a time, the
// screens cycling, and a new score brings its board on screen. Nicknames go in as textContent only.
import { io } from 'socket.io-client';

import { $, el, getJson } from '../shared/common.js';
import { figure, kioskEmptyText, kioskPages, roundOneNote } from '../shared/logic.js';
import { noteInsecureContext } from '../shared/secure.js';

// In the footer, under the statistics: the page is a grid that fills the screen.
noteInsecureContext({ page: 'kiosk', within: document.querySelector('footer') });

const CYCLE_MS = 10_000;
/** @type {Object<string, {all?: import('../shared/wire.js').HighScore[], today?: import('../shared/wire.js').HighScore[]}>} */
let boards = {};
/** @type {import('../shared/wire.js').Statistics | null} */
let stats = null;
let page = 0;
let seen = null; // score ids shown so far (null before the first push)
let fresh = new Set();
let timer = null;

/**
 * @param {import('../shared/wire.js').HighScore[]} rows
 * @param {string} none
 */
function list(rows, none) {
  const items = rows.map((row) => {
    const item = el('li', '', { 'data-id': String(row.id) }, [
      el('span', row.nickname, { class: 'name' }),
      el('span', row.score, { class: 'points' }),
    ]);
    if (fresh.has(row.id)) item.classList.add('new');
    return item;
  });
  if (!items.length) items.push(el('li', none, { class: 'none' }));
  return el('ol', '', { class: 'board' }, items);
}

function board(players) {
  const rows = boards[String(players)] ?? {};
  const all = rows.all ?? [];
  const today = rows.today ?? [];
  const title = `${players} player${players === 1 ? '' : 's'}`;
  return el('section', '', { class: 'count', id: `board-${players}`, 'data-players': String(players) }, [
    el('h2', title),
    el('div', '', { class: 'lists' }, [
      el('div', '', { class: 'today' }, [el('h3', 'Today'), list(today, all.length ? 'None today yet' : 'None registered yet')]),
      el('div', '', { class: 'all' }, [el('h3', 'All time'), list(all, 'None registered yet')]),
    ]),
  ]);
}

function show(index) {
  const pages = kioskPages(boards);
  page = index % pages.length;
  const anyScore = Object.keys(boards).length > 0;
  $('empty').hidden = anyScore;
  $('empty').textContent = kioskEmptyText(stats);
  $('boards').hidden = !anyScore;
  $('boards').replaceChildren(...(anyScore ? pages[page].map(board) : []));
  document.body.dataset.page = String(page);
  document.body.dataset.players = pages[page].join(',');
  showLeague(pages[page]);
}

// With [league] arena: every arena's best for the player counts on screen, each with its arena.
const LEAGUE_ROWS = 3; // below this arena's boards, on the same TV screen
let league = null;
function showLeague(counts) {
  $('league').hidden = !league;
  if (!league) return;
  $('league-boards').replaceChildren(...counts.map((players) => {
    const rows = (league.boards?.[String(players)] ?? []).slice(0, LEAGUE_ROWS);
    const items = rows.map((row) => el('li', '', { 'data-id': String(row.id) }, [
      el('span', row.nickname, { class: 'name' }),
      el('span', row.arena || '–', { class: 'arena' }),
      el('span', row.score, { class: 'points' }),
    ]));
    if (!items.length) items.push(el('li', 'None in the league yet', { class: 'none' }));
    return el('div', '', { class: 'league-count', 'data-players': String(players) }, [
      el('h3', `${players} player${players === 1 ? '' : 's'}`),
      el('ol', '', { class: 'board' }, items),
    ]);
  }));
}

function schedule() {
  clearTimeout(timer);
  if (kioskPages(boards).length < 2) return; // one screen: nothing to cycle
  timer = setTimeout(() => {
    fresh = new Set();
    show(page + 1);
    schedule();
  }, CYCLE_MS);
}

function statistics() {
  $('games').textContent = figure(stats?.games_played);
  $('avg-round').textContent = figure(stats?.average_round, 1);
  $('best-round').textContent = figure(stats?.highest_round);
  $('avg-score').textContent = figure(stats?.average_score, 0);
  $('best-score').textContent = figure(stats?.highest_score);
  const note = roundOneNote(stats);
  $('round-one').hidden = !note;
  $('round-one').textContent = note;
}

/** @param {import('../shared/wire.js').KioskScores} message */
function onScores(message) {
  if (message?.error) {
    $('link').dataset.state = 'error';
    $('link').textContent = message.error;
    return;
  }
  $('link').dataset.state = 'connected';
  boards = message?.boards ?? {};
  stats = message?.statistics ?? null;
  league = message?.league ?? null;
  statistics();
  // A score not seen before: show its screen now, marked, and restart the cycle from there.
  const ids = new Map();
  for (const [players, rows] of Object.entries(boards)) {
    for (const row of [...(rows.today ?? []), ...(rows.all ?? [])]) ids.set(row.id, Number(players));
  }
  const newest = seen ? [...ids.keys()].filter((id) => !seen.has(id)) : [];
  seen = new Set(ids.keys());
  fresh = new Set(newest);
  const target = newest.length ? ids.get(newest[newest.length - 1]) : null;
  const pages = kioskPages(boards);
  const found = target === null ? -1 : pages.findIndex((p) => p.includes(target));
  show(found >= 0 ? found : Math.min(page, pages.length - 1));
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
show(0);
showJoin();
