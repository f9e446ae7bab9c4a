// The player view: one WebGL canvas with the undistorted robot video and, over it, the world drawn
// through a virtual camera that is the robot's real camera at the pose stamped on the shown frame.
import * as THREE from 'three';

import {
  cameraMatrixWorld,
  cameraPose,
  checkIntrinsics,
  projectionFromIntrinsics,
  viewIntrinsics,
} from './camera.js';
import { FramePacer } from './pacing.js';
import { ResolutionGovernor } from './resolution.js';
import { FrameStats } from './stats.js';
import { VideoLayer, decodeJpeg } from './video.js';
import { World } from './world.js';
import { Zombies } from './zombies.js';

const NEAR = 0.01;
const FAR = 100;
// A frame the server had no pose for is not drawn while posed frames keep coming (the last one
// arrived within this many ms): drawn with another frame's pose, its overlay would be off by the
// robot's motion between them. Once the track is lost for longer the video goes on, the overlay
// at the last pose.
const UNPOSED_HOLD_MS = 1000;

/** @typedef {{set: (fn: () => void, ms: number) => unknown, clear: (id: unknown) => void}} Timers */
/** @type {Timers} */
const WINDOW_TIMERS = {
  set: (fn, ms) => setTimeout(fn, ms),
  clear: (id) => clearTimeout(/** @type {number} */ (id)),
};

export class PlayerView {
  /**
   * `canvas`: the element to draw on; its drawing buffer is its CSS box times `pixelRatio`, times
   * the dynamic resolution scale (0.5-1, following the frame time) unless `adaptive` is false.
   */
  constructor(
    canvas,
    {
      pixelRatio = window.devicePixelRatio || 1,
      adaptive = true,
      decoder = 'auto',
      timers = WINDOW_TIMERS,
    } = {},
  ) {
    this.canvas = canvas;
    // The one timer the view sets (a due render waiting for a decode) goes through `timers`, so
    // a test that steps the animation frames (`frame(now)`) also decides when it fires.
    this.timers = timers;
    this.decoder = decoder;
    this.pixelRatio = pixelRatio;
    this.governor = adaptive ? new ResolutionGovernor() : null;
    this.pacer = new FramePacer();
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: false, powerPreference: 'high-performance' });
    this.renderer.setPixelRatio(pixelRatio);
    this.renderer.autoClearColor = false; // the video quad covers every pixel the overlay leaves
    this.scene = new THREE.Scene();
    this.camera = new THREE.Camera();
    this.camera.matrixAutoUpdate = false;
    this.camera.matrixWorldAutoUpdate = false; // placed from the frame's pose only
    const sky = new THREE.HemisphereLight(0xffffff, 0x404040, 2.2);
    sky.position.set(0, 0, 1); // the world is z up
    this.scene.add(sky);
    const sun = new THREE.DirectionalLight(0xffffff, 1.2);
    sun.position.set(0.3, -0.5, 1);
    this.scene.add(sun);
    this.video = new VideoLayer();
    this.world = new World();
    this.zombies = new Zombies();
    this.scene.add(this.video.mesh, this.world.group, this.zombies.group);
    this.stats = new FrameStats();
    this.intrinsics = null;
    this.offset = { forward: 0, right: 0, up: 0 };
    this.baseHeight = 0;
    this.pose = { x: 0, y: 0, yaw: 0 }; // the pose of the frame on screen
    this.eye = [0, 0, 0]; // the camera position of that pose
    this.pending = null; // the newest decoded frame not yet drawn: {bitmap, pose, arrival}
    this.decoding = 0;
    this.waiting = null; // {now, timer}: a due render waiting for the decode in flight
    this.seq = 0; // arrival order; an older frame finishing its decode late is dropped
    this.shownSeq = -1;
    this.drawn = []; // frames drawn and not yet on screen: {arrival, end, fence, frames}
    this.posedArrival = -Infinity; // arrival time of the newest posed frame drawn
    this.size = [0, 0];
    this.last = 0;
    this.running = false;
    this.changed = true; // something to draw even without a new video frame
    this.onFrameDrawn = null; // (pose) => void, after a new video frame is drawn with its overlay
  }

  /**
   * The robot camera, as the server sends it on join: intrinsics {fx, fy, cx, cy, width, height,
   * dist: {k1, k2, p1, p2, k3}} at the stream's resolution, the mount offset {forward, right, up}
   * and the height of the tracked point that `up` is counted from.
   */
  setCamera(intrinsics, offset, baseHeight = 0) {
    this.intrinsics = checkIntrinsics(intrinsics);
    this.offset = { forward: 0, right: 0, up: 0, ...offset };
    this.baseHeight = baseHeight;
    this.video.setCalibration(intrinsics);
    this.size = [0, 0]; // recompute the view intrinsics on the next frame
  }

  /**
   * A video frame arrived: JPEG bytes and the robot pose {x, y, yaw} at its capture time, or null
   * when the server had no track then (the video still updates; the overlay keeps the last pose).
   */
  async pushFrame(bytes, pose, arrival = performance.now()) {
    const seq = (this.seq += 1);
    this.decoding += 1;
    let bitmap;
    let decodedAt;
    try {
      bitmap = await decodeJpeg(bytes, this.decoder);
      decodedAt = performance.now();
      this.stats.decoded(decodedAt - arrival);
    } catch (err) {
      this.stats.badFrames += 1;
      return false;
    } finally {
      this.decoding -= 1;
    }
    if (seq <= this.shownSeq || (this.pending && this.pending.seq > seq)) {
      bitmap.close(); // a newer frame got there first
      return false;
    }
    this.pending?.bitmap.close();
    this.pending = { bitmap, pose, arrival, seq, decodedAt };
    if (this.waiting) this.#drawWaiting(); // the due render draws this frame, in its refresh
    return true;
  }

  /** Draw again on the next animation frame (the world or the markers changed). */
  invalidate() {
    this.changed = true;
  }

  /** The latest game state as rows: {zombies: [{id, kind, state, x, y, yaw}], bullets: [{x, y}], pickups}. */
  setGame(game) {
    this.changed = true;
    if (game.zombies) this.zombies.update(game.zombies);
    if (game.bullets) this.bullets = game.bullets;
    if (game.pickups) this.pickups = game.pickups;
  }

  start() {
    this.running = true;
    const loop = (now) => {
      if (!this.running) return;
      this.frame(now);
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  stop() {
    this.running = false;
  }

  /** One animation frame at time `now` (ms). */
  frame(now) {
    this.pacer.tick(now);
    this.#presented(now);
    if (this.waiting) {
      // A render waiting for a decode is drawn by the next animation frame at the latest (by
      // the decode or its timer before that; later only with a wait of over a refresh).
      if (now - this.waiting.now < this.pacer.decodeWait * this.pacer.refreshMs) return;
      this.#drawWaiting();
    }
    this.#draw(now);
  }

  #drawWaiting() {
    const { now, timer } = this.waiting;
    this.timers.clear(timer);
    this.waiting = null;
    this.#draw(now, false);
  }

  /** Draw what is new at animation frame `now`; `mayWait`: a due render may wait for a decode. */
  #draw(now, mayWait = true) {
    const resized = this.#resize();
    let fresh = null;
    if (this.pending) {
      fresh = this.pending;
      this.pending = null;
      this.shownSeq = fresh.seq;
      if (fresh.pose) {
        this.pose = fresh.pose;
        this.posedArrival = fresh.arrival;
      } else if (fresh.arrival - this.posedArrival < UNPOSED_HOLD_MS) {
        fresh.bitmap.close(); // the last posed frame stays, with its own pose
        this.stats.held += 1;
        fresh = null;
      } else this.stats.unposed += 1;
      if (fresh) this.video.show(fresh.bitmap);
    }
    if (fresh || resized) this.#placeCamera();
    // Nothing new and nothing moving (no zombies, bullets or pickups): the canvas keeps showing
    // the last render, and software WebGL's time is left to the rest of the machine.
    const moving = this.zombies.records.size > 0 || this.bullets?.length || this.pickups?.length;
    if (!fresh && !resized && !moving && !this.changed) {
      this.last = 0; // no frame time while nothing is drawn
      return;
    }
    // Between video frames the zombies move on the pacer's interval; a machine that cannot
    // render on every refresh renders on every other one, and the decodes fall in between.
    if (!fresh && !resized && !this.pacer.due(now, this.last)) return;
    // A video frame is being decoded: drawn now, this render would be followed by the frame's
    // own one refresh later, two renders back to back that software WebGL cannot finish in
    // time. It waits for the decode (a few ms) and draws that frame, within this refresh.
    if (!fresh && !resized && mayWait && this.decoding > 0) {
      const wait = this.pacer.decodeWait * this.pacer.refreshMs;
      const timer = this.timers.set(() => this.waiting && this.#drawWaiting(), wait);
      this.waiting = { now, timer };
      return;
    }
    const dt = this.last ? Math.min((now - this.last) / 1000, 0.1) : 0;
    if (this.last) {
      const ms = now - this.last;
      const interval = this.pacer.interval;
      this.stats.frame(ms);
      this.pacer.sample(ms, now);
      // The resolution follows the time per refresh the interval allows: at two refreshes per
      // render a 33 ms frame is on time, and only a machine that misses that gives up pixels.
      const scale = this.governor?.sample(ms / interval, now);
      if (scale) this.renderer.setPixelRatio(this.pixelRatio * scale);
    }
    this.last = now;
    this.changed = false;
    this.zombies.animate(dt, this.eye);
    if (this.bullets) this.world.setBullets(this.bullets, this.eye[2], this.eye);
    if (this.pickups) this.world.setPickups(this.pickups, now / 1000);
    const start = fresh ? performance.now() : 0;
    this.renderer.render(this.scene, this.camera);
    if (fresh) {
      const end = performance.now();
      this.stats.stage('wait', start - fresh.decodedAt);
      this.stats.stage('draw', end - start);
      const gl = this.renderer.getContext();
      const fence = gl.fenceSync ? gl.fenceSync(gl.SYNC_GPU_COMMANDS_COMPLETE, 0) : null;
      this.drawn.push({ arrival: fresh.arrival, end, fence, frames: 0 });
      this.onFrameDrawn?.(this.pose);
    }
  }

  /**
   * Frames drawn earlier are on screen at the start of the first animation frame after the one
   * that drew them at which WebGL has also finished drawing them (their fence has signalled):
   * the compositor can show them from then on.
   */
  #presented(now) {
    const gl = this.renderer.getContext();
    while (this.drawn.length) {
      const d = this.drawn[0];
      d.frames += 1;
      if (d.frames === 1) this.stats.arrivalToNextFrame(now - d.arrival);
      if (d.fence && gl.getSyncParameter(d.fence, gl.SYNC_STATUS) !== gl.SIGNALED) return;
      if (d.fence) gl.deleteSync(d.fence);
      this.stats.stage('gpu', now - d.end);
      this.stats.arrivalToScreen(now - d.arrival);
      this.drawn.shift();
    }
  }

  #resize() {
    const w = this.canvas.clientWidth;
    const h = this.canvas.clientHeight;
    const ratio = this.renderer.getPixelRatio();
    const bw = Math.round(w * ratio);
    const bh = Math.round(h * ratio);
    if (!this.intrinsics || (bw === this.size[0] && bh === this.size[1])) return false;
    this.size = [bw, bh];
    this.renderer.setSize(w, h, false);
    const buffer = this.renderer.getDrawingBufferSize(new THREE.Vector2());
    const view = viewIntrinsics(this.intrinsics, buffer.x, buffer.y);
    this.view = view;
    this.video.setView(view);
    this.camera.projectionMatrix.fromArray(projectionFromIntrinsics(view, NEAR, FAR));
    this.camera.projectionMatrixInverse.copy(this.camera.projectionMatrix).invert();
    return true;
  }

  #placeCamera() {
    const pose = cameraPose(this.pose, this.offset, this.baseHeight);
    this.eye = pose.position;
    this.camera.matrixWorld.fromArray(cameraMatrixWorld(pose));
    this.camera.matrixWorldInverse.copy(this.camera.matrixWorld).invert();
  }
}
