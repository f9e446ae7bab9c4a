// Zombies drawn as rigid limb hierarchies (hips -> legs, torso -> head -> eyes, torso -> arms),
// one InstancedMesh per (kind, body part): shared geometry and materials, a few draw calls for any
// number of zombies, and per frame only matrix arithmetic into preallocated objects.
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
// materials then cost software WebGL (SwiftShader) the least per pixel, and the blocky bodies
// still read as solid. Order of BoxGeometry's groups: +x, -x, +y, -y, +z, -z.
const FACE_LIGHT = [0.92, 0.62, 0.78, 0.7, 1.0, 0.45];

function shadedBox() {
  const box = new THREE.BoxGeometry(1, 1, 1);
  const colors = new Float32Array(box.attributes.position.count * 3);
  for (const [face, group] of box.groups.entries()) {
    for (let i = group.start; i < group.start + group.count; i += 1) {
      const v = box.index.getX(i);
      colors.fill(FACE_LIGHT[face], 3 * v, 3 * v + 3);
    }
  }
  box.setAttribute('color', new THREE.BufferAttribute(colors, 3));
  return box;
}

// Nothing is drawn below the floor: a rising or sinking zombie is cut off at z = 0 (the video
// has no depth to hide it).
const FLOOR = [new THREE.Plane(new THREE.Vector3(0, 0, 1), 0)];

function materialsFor(colors) {
  const lit = (color) =>
    new THREE.MeshBasicMaterial({ color, vertexColors: true, clippingPlanes: FLOOR });
  return {
    skin: lit(colors.skin),
    shirt: lit(colors.shirt),
    pants: lit(colors.pants),
    eyes: new THREE.MeshBasicMaterial({ color: colors.eyes, clippingPlanes: FLOOR }),
  };
}

export class Zombies {
  /** `capacity`: the most zombies of one kind drawn at once. */
  constructor(capacity = 128) {
    this.group = new THREE.Group();
    this.capacity = capacity;
    this.geometry = shadedBox();
    this.meshes = {}; // kind -> part name -> InstancedMesh
    this.all = [];
    for (const [kind, spec] of Object.entries(KINDS)) {
      const mats = materialsFor(spec.colors);
      this.meshes[kind] = {};
      for (const part of PARTS) {
        const mesh = new THREE.InstancedMesh(this.geometry, mats[part.mat], capacity);
        mesh.count = 0;
        mesh.frustumCulled = false; // the instances span the arena; the bounding sphere would not
        mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
        mesh.userData.kind = kind;
        this.meshes[kind][part.name] = mesh;
        this.all.push(mesh);
        this.group.add(mesh);
      }
    }
    this.records = new Map(); // id -> record
    this.free = [];
    this.generation = 0;
    this.counts = Object.fromEntries(Object.keys(KINDS).map((k) => [k, 0]));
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

  /** Advance every zombie by dt seconds and write the instance matrices. */
  animate(dt) {
    for (const kind in this.counts) this.counts[kind] = 0;
    for (const rec of this.records.values()) {
      advance(rec, dt);
      if (rec.state === 'dead' && rec.since > GONE_AFTER_S) {
        this.records.delete(rec.id);
        this.free.push(rec);
        continue;
      }
      const index = this.counts[rec.kind];
      if (index >= this.capacity) continue;
      this.counts[rec.kind] = index + 1;
      this.#place(rec, index);
    }
    for (const mesh of this.all) {
      mesh.count = this.counts[mesh.userData.kind];
      mesh.instanceMatrix.needsUpdate = true;
    }
  }

  /** How many zombies are drawn (dying ones included). */
  get drawn() {
    return this.records.size;
  }

  #place(rec, index) {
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
    const meshes = this.meshes[rec.kind];
    for (const p of PARTS) {
      const parent = p.parent === 'torso' ? torso : p.parent === 'head' ? head : root;
      part.copy(parent).multiply(t.makeTranslation(p.joint[0] * bulk, p.joint[1] * bulk, p.joint[2]));
      for (let i = 0; i < p.turns.length; i += 1) {
        const turn = p.turns[i];
        part.multiply(r.makeRotationAxis(AXES[turn[0]], turn[2] * j[turn[1]]));
      }
      if (p.name === 'torso') torso.copy(part);
      else if (p.name === 'head') head.copy(part);
      part.multiply(t.makeTranslation(0, 0, (p.hang * p.box[2]) / 2));
      part.multiply(r.makeScale(p.box[0] * bulk, p.box[1] * bulk, p.box[2]));
      meshes[p.name].setMatrixAt(index, part);
    }
  }
}
