import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  age,
  byteSize,
  checkNickname,
  figure,
  homeView,
  mapTransform,
  kioskEmptyText,
  kioskPages,
  roundOneNote,
  videoCaption,
  videoStatusText,
} from '../shared/logic.js';

test('nicknames are trimmed, 1 to 24 characters, without control characters', () => {
  assert.deepEqual(checkNickname('  Ada  '), { nickname: 'Ada' });
  assert.match(checkNickname('   ').error, /1 to 24/);
  assert.match(checkNickname('x'.repeat(25)).error, /25 characters is too long/);
  assert.deepEqual(checkNickname('x'.repeat(24)), { nickname: 'x'.repeat(24) });
  assert.match(checkNickname('a\u0007b').error, /U\+0007/);
  assert.match(checkNickname('a\u202Eb').error, /U\+202E/);
  assert.match(checkNickname('<img src=x onerror=alert(1)>').error, /28 characters/);
  assert.deepEqual(checkNickname('<svg onload=alert(1)>'), { nickname: '<svg onload=alert(1)>' });
  assert.deepEqual(checkNickname('Zoë 🧟'), { nickname: 'Zoë 🧟' });
});

test('home: Start when a lobby is open, wait while a game runs, no robot free after a refusal', () => {
  const lobby = { state: 'lobby', round: 0, score: 0, players: [], zombies: 0 };
  assert.equal(homeView(lobby, { seat: null }).start.enabled, true);
  const running = homeView({ ...lobby, state: 'running', players: [{}], zombies: 4 }, { seat: null });
  assert.equal(running.start.enabled, false);
  assert.match(running.message, /Game running, wait/);
  assert.match(running.detail, /1 player · 4 zombies/);
  const refused = homeView(lobby, { seat: null }, 'no robot free: every robot is taken');
  assert.equal(refused.message, 'No robot free: try again in a moment.');
  const inRun = homeView(
    lobby, { seat: null }, 'no robot free: every robot is taken, offline or not tracked (r1 is in a mission run)',
  );
  assert.equal(inRun.message, 'No robot free: try again in a moment (r1 is in a mission run).');
  const seated = homeView(lobby, { seat: { robot: 'r1', player: 'p-1' } });
  assert.equal(seated.start.shown, false);
  assert.match(seated.message, /r1 is yours/);
  assert.equal(homeView(null, null).start.enabled, false);
  const over = homeView({ ...lobby, state: 'over' }, { seat: null, last_game: { score: 40, registered: false } });
  assert.deepEqual(over.register, { score: 40, href: '/register' });
  assert.equal(homeView(lobby, { seat: null, last_game: { score: 4, registered: true } }).register, null);
});

test('the kiosk shows 1 and 2 players side by side first, then the others two at a time', () => {
  assert.deepEqual(kioskPages({}), [[1, 2]]);
  assert.deepEqual(kioskPages({ 2: {} }), [[1, 2]]);
  assert.deepEqual(kioskPages({ 1: {}, 3: {}, 10: {} }), [[1, 2], [3, 10]]);
  assert.deepEqual(kioskPages({ 5: {}, 3: {}, 4: {} }), [[1, 2], [3, 4], [5]]);
});

test('an empty kiosk says what it has, and what its statistics leave out', () => {
  assert.equal(kioskEmptyText(null), 'No games yet. Play one!');
  assert.equal(kioskEmptyText({ games_played: 0, round_one_games: 0 }), 'No games yet. Play one!');
  assert.equal(kioskEmptyText({ games_played: 1, round_one_games: 0 }),
    '1 game played, none on the board yet: enter a nickname after your game.');
  assert.match(kioskEmptyText({ games_played: 0, round_one_games: 2 }), /^2 games played, none/);
  assert.equal(roundOneNote({ round_one_games: 0 }), '');
  assert.equal(roundOneNote({ round_one_games: 1 }), 'Not counted: 1 game that ended in round 1.');
  assert.equal(roundOneNote({ round_one_games: 3 }), 'Not counted: 3 games that ended in round 1.');
});

test('figures and ages', () => {
  assert.equal(figure(null), '–');
  assert.equal(figure(3.25, 1), '3.3');
  assert.equal(figure(12), '12');
  assert.equal(age(0.42), '0.4 s');
  assert.equal(age(65), '65 s');
  assert.equal(age(600), '10 min');
});

test('the map keeps the arena aspect ratio and puts y up', () => {
  const t = mapTransform({ x_min: -1.5, y_min: -1, x_max: 1.5, y_max: 1 }, 340, 240, 20);
  assert.equal(t.scale, 100);
  assert.equal(t.x(-1.5), 20);
  assert.equal(t.x(1.5), 320);
  assert.equal(t.y(-1), 220);
  assert.equal(t.y(1), 20);
});

test('console video: the stamped pose and the latency of a frame, the camera state in words', () => {
  const header = { robot: 'r1', seq: 7, t: 10, pose: { x: 0.5, y: -0.25, yaw: Math.PI / 2 }, age_s: 0.1042 };
  assert.equal(videoCaption(header, 15.6), 'frame 7 · x 0.500 m · y -0.250 m · yaw 90.0° · latency 120 ms');
  assert.equal(videoCaption({ ...header, pose: null, age_s: undefined }, 3), 'frame 7 · no pose (not tracked when taken)');
  assert.equal(videoStatusText({ robot: 'r1', status: 'streaming' }), "r1's camera: streaming");
  assert.equal(
    videoStatusText({ robot: 'r1', status: 'offline', reason: 'stream ended' }),
    "r1's camera is offline (stream ended): reconnecting…",
  );
  assert.equal(videoStatusText({ robot: 'r2', status: 'no camera', reason: 'robot r2 has no camera' }), 'r2 has no camera.');
  assert.equal(
    videoStatusText({ robot: 'r1', status: 'stalled', reason: 'no frame for more than 1 s' }),
    "r1's camera is stalled: no frame for more than 1 s",
  );
});

test('file sizes read as people write them', () => {
  assert.equal(byteSize(512), '512 B');
  assert.equal(byteSize(3400), '3.4 kB');
  assert.equal(byteSize(12_345_678), '12 MB');
  assert.equal(byteSize(1.5e9), '1.5 GB');
});
