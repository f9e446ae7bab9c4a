// Zombies drawn as rigid limb hierarchies (hips -> legs, torso -> head -> eyes, torso -> arms):
// every body part of every zombie is a box in one shared vertex buffer with one material, drawn
// in a single call; per frame only arithmetic into preallocated arrays.
import * as THREE from 'three';

import { GONE_AFTER_S, KINDS, advance, kindOf, newRecord } from './zombie-anim.js';

// Body parts in a zombie of height 1 (scaled per kind): local x forward, y left, z up.
// `joint`: the part's pivot in its parent's frame; `turns`: rotations about its pivot, [axis,
// joint-angle name, sign] applied in order; `box`: size; `hang`: the box centre below (-1) or
// above (+1) the pivot along z, or on it (0).
const PARTS = [
  { name: 'legL', parent: 'root', joint: [0, 0.07, 0.45], box: [0.1, 0.09, 0.45], hang: -1, mat: 'pants', turns: [['y', 'hipL', -1]] },
  { name: 'legR', parent: 'root', joint: [0, -0.07, 0.45], box: [0.1, 0.09, 0.45], hang: -1, mat: 'pants', turns: [['y', 'hipR', -1]] },
  { name: 'torso', parent: 'root', joint: [0, 0, 0.45], box: [0.15, 0.26, 0.34], hang: 1, mat: 'shirt', turns: [['y', 'pitch', 1], ['x', 'roll', 1]] },
  { name: 'head', parent: 'torso', joint: [0.02, 0, 0.35], box: [0.16, 0.15, 0.17], hang: 1, mat: 'skin', turns: [['z', 'headYaw', 1], ['y', 'headPitch', 1]] },
  { name: 'eyeL', parent: 'head', joint: [0.081, 0.038, 0.1], box: [0.01, 0.035, 0.025], hang: 0, mat: 'eyes', turns: [] },
  { name: 'eyeR', parent: 'head', joint: [0.081, -0.038, 0.1], box: [0.01, 0.035, 0.025], hang: 0, mat: 'eyes', turns: [] },
  { name: 'armL', parent: 'torso', joint: [0, 0.165, 0.31], box: [0.07, 0.07, 0.32], hang: -1, mat: 'skin', turns: [['y', 'armL', 1]] },
  { name: 'armR', parent: 'torso', joint: [0, -0.165, 0.31], box: [0.07, 0.07, 0.32], hang: -1, mat: 'skin', turns: [['y', 'armR', 1]] },
]; // prettier-ignore

const AXES = { x: new THREE.Vector3(1, 0, 0), y: new THREE.Vector3(0, 1, 0), z: new THREE.Vector3(0, 0, 1) };

// Light baked into the box's faces (+x front, -x back, ±y sides, +z top, -z bottom): unlit
// then costs software WebGL (SwiftShader) the least per pixel, and the blocky bodies still read as
// solid. BoxGeometry's faces come in this order, four vertices each. Eyes glow: unshaded.
const FACE_LIGHT = [0.92, 0.62, 0.78, 0.7, 1.0, 0.45];
const BOX = new THREE.BoxGeometry(1, 1, 1);
const BOX_VERTICES = BOX.attributes.position.array; // 24 corners of the unit cube, by face
const BOX_INDEX = BOX.index.array; // 36
const PART_VERTICES = BOX_VERTICES.length / 3;
const ZOMBIE_VERTICES = PARTS.length * PART_VERTICES;

/**
 * Per kind, the vertex colours of one zombie as they go on screen (sRGB): the light is applied
 * in linear space as a lit material would, and the colour is converted here once instead of in
 * every pixel.
 */
function kindColors(colors) {
  const out = new Float32Array(ZOMBIE_VERTICES * 3);
  const c = new THREE.Color();
  const rgb = { r: 0, g: 0, b: 0 };
  PARTS.forEach((part, p) => {
    for (let v = 0; v < PART_VERTICES; v += 1) {
      const light = part.mat === 'eyes' ? 1 : FACE_LIGHT[Math.floor(v / 4)];
      c.setHex(colors[part.mat]).multiplyScalar(light).getRGB(rgb, THREE.SRGBColorSpace);
      out.set([rgb.r, rgb.g, rgb.b], 3 * (p * PART_VERTICES + v));
    }
  });
  return out;
}

// The cheapest shading there is: the vertex colour, already in the output's colour space.
const SHADED = {
  vertexColors: true,
  vertexShader: /* glsl */ `
varying vec3 shade;
void main() {
  shade = color;
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`,
  fragmentShader: /* glsl */ `
varying vec3 shade;
void main() {
  gl_FragColor = vec4(shade, 1.0);
}`,
};

export class Zombies {
  /**
   * `capacity`: the most zombies drawn at once. All of them are one mesh, drawn in one call:
   * software WebGL pays per draw and per instance far more than per vertex, so every frame the
   * boxes' corners are transformed here and uploaded as one vertex buffer.
   */
  constructor(capacity = 256) {
    this.group = new THREE.Group();
    this.capacity = capacity;
    const vertices = capacity * ZOMBIE_VERTICES;
    this.positions = new THREE.BufferAttribute(new Float32Array(vertices * 3), 3);
    this.positions.setUsage(THREE.DynamicDrawUsage);
    this.colors = new THREE.BufferAttribute(new Float32Array(vertices * 3), 3);
    this.colors.setUsage(THREE.DynamicDrawUsage);
    const Index = vertices <= 65536 ? Uint16Array : Uint32Array;
    const index = new Index(capacity * PARTS.length * BOX_INDEX.length);
    for (let box = 0; box < capacity * PARTS.length; box += 1) {
      for (let i = 0; i < BOX_INDEX.length; i += 1) {
        index[box * BOX_INDEX.length + i] = box * PART_VERTICES + BOX_INDEX[i];
      }
    }
    this.geometry = new THREE.BufferGeometry();
    this.geometry.setAttribute('position', this.positions);
    this.geometry.setAttribute('color', this.colors);
    this.geometry.setIndex(new THREE.BufferAttribute(index, 1));
    this.geometry.setDrawRange(0, 0);
    this.material = new THREE.ShaderMaterial(SHADED);
    this.mesh = new THREE.Mesh(this.geometry, this.material);
    this.mesh.frustumCulled = false; // the zombies span the arena; no bounding sphere kept
    this.group.add(this.mesh);
    this.kindColors = Object.fromEntries(Object.entries(KINDS).map(([k, spec]) => [k, kindColors(spec.colors)]));
    this.slotKinds = new Array(capacity).fill(null); // the kind whose colours each slot holds
    this.records = new Map(); // id -> record
    this.order = []; // the records drawn this frame, nearest first
    this.free = [];
    this.generation = 0;
    this.count = 0; // zombies drawn in the last frame
    // Scratch matrices: no allocation per frame.
    this.m = {
      root: new THREE.Matrix4(),
      torso: new THREE.Matrix4(),
      head: new THREE.Matrix4(),
      part: new THREE.Matrix4(),
      t: new THREE.Matrix4(),
      r: new THREE.Matrix4(),
    };
  }

  /** The latest game snapshot's zombies: [{id, kind, x, y, yaw, state}]. */
  update(list) {
    this.generation += 1;
    for (const z of list) {
      let rec = this.records.get(z.id);
      if (rec === undefined) {
        rec = this.free.pop() ?? newRecord();
        rec.id = z.id;
        rec.kind = kindOf(z.kind);
        rec.x = rec.tx = z.x;
        rec.y = rec.ty = z.y;
        rec.yaw = rec.tyaw = z.yaw ?? 0;
        rec.state = '';
        rec.phase = Math.random();
        this.records.set(z.id, rec);
      }
      const state = z.state ?? 'walk';
      if (state !== rec.state && rec.state !== 'dead') {
        rec.state = state;
        rec.since = 0;
      }
      rec.tx = z.x;
      rec.ty = z.y;
      if (Number.isFinite(z.yaw)) rec.tyaw = z.yaw;
      rec.seen = this.generation;
    }
    // A zombie that left the snapshot alive was killed: let it fall where it stood.
    for (const rec of this.records.values()) {
      if (rec.seen !== this.generation && rec.state !== 'dead') {
        rec.state = 'dead';
        rec.since = 0;
        rec.tx = rec.x;
        rec.ty = rec.y;
      }
    }
  }

  /**
   * Advance every zombie by dt seconds and write the vertex buffer, nearest to the camera
   * position `eye` [x, y, z] first: the depth test then spares the pixels hidden behind them.
   */
  animate(dt, eye = null) {
    const order = this.order;
    order.length = 0;
    for (const rec of this.records.values()) {
      advance(rec, dt);
      if (rec.state === 'dead' && rec.since > GONE_AFTER_S) {
        this.records.delete(rec.id);
        this.free.push(rec);
        continue;
      }
      rec.range = eye ? (rec.x - eye[0]) ** 2 + (rec.y - eye[1]) ** 2 : 0;
      order.push(rec);
    }
    if (eye) order.sort(nearestFirst);
    const n = Math.min(order.length, this.capacity);
    for (let slot = 0; slot < n; slot += 1) {
      const rec = order[slot];
      if (this.slotKinds[slot] !== rec.kind) this.#paint(slot, rec.kind);
      this.#place(rec, slot);
    }
    this.count = n;
    const floats = n * ZOMBIE_VERTICES * 3;
    this.geometry.setDrawRange(0, n * PARTS.length * BOX_INDEX.length);
    this.positions.clearUpdateRanges();
    this.positions.addUpdateRange(0, floats);
    this.positions.needsUpdate = floats > 0;
  }

  /** How many zombies are drawn (dying ones included). */
  get drawn() {
    return this.records.size;
  }

  #paint(slot, kind) {
    this.slotKinds[slot] = kind;
    const start = slot * ZOMBIE_VERTICES * 3;
    this.colors.array.set(this.kindColors[kind], start);
    this.colors.addUpdateRange(start, ZOMBIE_VERTICES * 3);
    this.colors.needsUpdate = true;
  }

  #place(rec, slot) {
    const spec = KINDS[rec.kind];
    const j = rec.joints;
    const { root, torso, head, part, t, r } = this.m;
    const size = spec.height;
    const bulk = spec.bulk;
    // root = T(x, y, -sink) Rz(yaw) S(height) Ry(fall) T(0, 0, bob); bulk widens the boxes.
    root.makeTranslation(rec.x, rec.y, -j.sink * size);
    root.multiply(r.makeRotationZ(rec.yaw));
    root.multiply(t.makeScale(size, size, size));
    root.multiply(r.makeRotationY(j.fall));
    root.multiply(t.makeTranslation(0, 0, j.bob));
    const out = this.positions.array;
    for (let p = 0; p < PARTS.length; p += 1) {
      const bone = PARTS[p];
      const parent = bone.parent === 'torso' ? torso : bone.parent === 'head' ? head : root;
      part.copy(parent).multiply(t.makeTranslation(bone.joint[0] * bulk, bone.joint[1] * bulk, bone.joint[2]));
      for (let i = 0; i < bone.turns.length; i += 1) {
        const turn = bone.turns[i];
        part.multiply(r.makeRotationAxis(AXES[turn[0]], /** @type {number} */ (turn[2]) * j[turn[1]]));
      }
      if (bone.name === 'torso') torso.copy(part);
      else if (bone.name === 'head') head.copy(part);
      part.multiply(t.makeTranslation(0, 0, (bone.hang * bone.box[2]) / 2));
      part.multiply(r.makeScale(bone.box[0] * bulk, bone.box[1] * bulk, bone.box[2]));
      transformBox(part.elements, out, 3 * (slot * ZOMBIE_VERTICES + p * PART_VERTICES));
    }
  }
}

const nearestFirst = (a, b) => a.range - b.range;

/**
 * The unit box's corners through column-major matrix `e`, written into `out` from `at`. Nothing
 * is drawn below the floor (the video has no depth to hide it): corners under z = 0 are lifted
 * onto it, so a rising or sinking zombie is cut off at the floor without a clipping plane, whose
 * per-pixel discard would cost software WebGL its early depth test.
 */
function transformBox(e, out, at) {
  for (let i = 0; i < BOX_VERTICES.length; i += 3) {
    const x = BOX_VERTICES[i];
    const y = BOX_VERTICES[i + 1];
    const z = BOX_VERTICES[i + 2];
    out[at + i] = e[0] * x + e[4] * y + e[8] * z + e[12];
    out[at + i + 1] = e[1] * x + e[5] * y + e[9] * z + e[13];
    out[at + i + 2] = Math.max(0, e[2] * x + e[6] * y + e[10] * z + e[14]);
  }
}
