import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  bearing,
  connectionText,
  halfFovOf,
  hitDirection,
  latencyText,
  minimapTransform,
  offscreenArrows,
  sideOf,
  videoDetail,
  videoText,
  videoUpdate,
} from '../play/hud-logic.js';

const robot = { x: 1, y: 1, yaw: Math.PI / 2 }; // facing +y

test('bearing and hit direction are relative to the heading, left positive', () => {
  assert.ok(Math.abs(bearing(robot, { x: 1, y: 2 })) < 1e-12);
  assert.ok(Math.abs(bearing(robot, { x: 0, y: 1 }) - Math.PI / 2) < 1e-12);
  assert.equal(hitDirection(robot, { x: 1, y: 3 }).side, 'front');
  assert.equal(hitDirection(robot, { x: -1, y: 1 }).side, 'left');
  assert.equal(hitDirection(robot, { x: 3, y: 1.2 }).side, 'right');
  assert.equal(hitDirection(robot, { x: 1.1, y: 0 }).side, 'behind');
  assert.equal(sideOf(Math.PI / 2), 'left');
  assert.equal(sideOf(-2), 'right');
  assert.equal(sideOf(7), 'front'); // 7 rad is 0.72 rad after a full turn
  assert.equal(sideOf(-Math.PI), 'behind');
});

test('arrows point to living zombies outside the view, nearest first', () => {
  const zombies = [
    { id: 1, x: 1, y: 2, state: 'walk' }, // ahead: in view
    { id: 2, x: 3, y: 1, state: 'walk' }, // right, 2 m
    { id: 3, x: 0.5, y: 1, state: 'attack' }, // left, 0.5 m
    { id: 4, x: -2, y: 1, state: 'dead' }, // dead: no arrow
    { id: 5, x: 1, y: -1, state: 'walk' }, // behind
  ];
  const arrows = offscreenArrows(robot, zombies, 0.5);
  assert.deepEqual(
    arrows.map((a) => [a.id, a.side]),
    [
      [3, 'left'],
      [2, 'right'],
      [5, 'left'],
    ],
  );
  assert.equal(offscreenArrows(robot, zombies, 0.5, 1).length, 1);
});

test('half field of view of a pinhole view', () => {
  const half = halfFovOf({ fx: 480, cx: 479.5, width: 960 });
  assert.ok(Math.abs(half - Math.PI / 4) < 1e-9, `${half}`);
});

test('minimap: bounds fit the canvas, +y is up', () => {
  const { toMap, scale } = minimapTransform({ x_min: -1, y_min: -0.5, x_max: 1, y_max: 0.5 }, 212, 112);
  assert.equal(scale, 100);
  assert.deepEqual(toMap(-1, 0.5), [6, 6]);
  assert.deepEqual(toMap(1, -0.5), [206, 106]);
});

test('connection and latency in words', () => {
  assert.equal(connectionText({ socket: 'connected' }), '');
  assert.match(connectionText({ socket: 'reconnecting', attempt: 2 }), /reconnecting \(attempt 2\)/);
  assert.equal(connectionText({ socket: 'connected', frozen: 'robot link down' }), 'Frozen: robot link down');
  assert.match(connectionText({ socket: 'connected', videoAgeMs: 3200 }), /No video for 3 s/);
  assert.equal(latencyText(84.6, Number.NaN), 'video 85 ms · input – ms');
  assert.equal(
    connectionText({ socket: 'offline', reason: 'press Start on the home page' }),
    'Disconnected from the arena: press Start on the home page',
  );
});

test('the robot camera going away and coming back, in words', () => {
  let video = videoUpdate(null, { robot: 'r1', status: 'connecting', reason: '' }, 0);
  assert.equal(videoText(video, 0), ''); // starting up: the "no video" line covers a long wait
  video = videoUpdate(video, { status: 'streaming', reason: '' }, 100);
  assert.equal(videoText(video, 100), ''); // the first stream is not "back"
  const raw = 'Response payload is not completed: <TransferEncodingError: 400>';
  const hint = 'the phone closed the video stream';
  video = videoUpdate(video, { status: 'offline', reason: raw, hint }, 1000);
  assert.equal(videoText(video, 1000), 'Robot camera lost: reconnecting…');
  assert.equal(videoDetail(video), hint); // the plain words; the raw reason is the console's
  assert.equal(video.reason, raw);
  assert.equal(videoDetail(videoUpdate(video, { status: 'offline', reason: raw, hint: 'x'.repeat(200) })).length, 80);
  assert.equal(videoDetail(videoUpdate(video, { status: 'offline', reason: raw, hint: '' })), '');
  video = videoUpdate(video, { status: 'connecting', reason: '' }, 1500);
  assert.equal(videoText(video, 1500), 'Robot camera lost: reconnecting…');
  assert.equal(videoDetail(video), hint); // the last reason, while it reconnects
  video = videoUpdate(video, { status: 'streaming', reason: '' }, 2000);
  assert.equal(videoText(video, 2000), 'Robot camera back');
  assert.equal(videoText(video, 4999), 'Robot camera back');
  assert.equal(videoText(video, 5000), '');
  assert.equal(videoDetail(video), '');
  assert.equal(videoText(videoUpdate(null, { status: 'no camera' }, 0), 0), 'Your robot has no camera');
  // The camera's words come after the connection and freeze, before the video's age.
  const camera = 'Robot camera lost: reconnecting…';
  assert.equal(connectionText({ socket: 'connected', camera, videoAgeMs: 5000 }), camera);
  assert.equal(connectionText({ socket: 'connected', frozen: 'x', camera }), 'Frozen: x');
  assert.match(connectionText({ socket: 'reconnecting', attempt: 1, camera }), /Connection lost/);
});
