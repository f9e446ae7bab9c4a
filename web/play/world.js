// Everything else drawn in the world frame (z up, metres): the arena's edges, obstacles, pickups,
// bullets and floor markers. Shared geometry and materials; bullets and pickups are instanced.
import * as THREE from 'three';

const EDGE_WIDTH = 0.02;
const EDGE_HEIGHT = 0.04;
const BULLET_RADIUS = 0.012;
const PICKUP_SIZE = 0.035;
const RING_INNER = 0.75; // a ring marker's inner radius, a share of its outer one
const PICKUP_COLORS = { health: 0x35e06a, rapid_fire: 0xffc93a };

function instanced(geometry, material, capacity) {
  const mesh = new THREE.InstancedMesh(geometry, material, capacity);
  mesh.count = 0;
  mesh.frustumCulled = false;
  mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  return mesh;
}

export class World {
  constructor({ bullets = 256, pickups = 16, markers = 16 } = {}) {
    this.group = new THREE.Group();
    this.box = new THREE.BoxGeometry(1, 1, 1);
    this.cylinder = new THREE.CylinderGeometry(1, 1, 1, 24).rotateX(Math.PI / 2); // axis z
    this.edgeMaterial = new THREE.MeshBasicMaterial({ color: 0xff5a36, transparent: true, opacity: 0.8 });
    this.obstacleMaterial = new THREE.MeshLambertMaterial({ color: 0x5b8cff, transparent: true, opacity: 0.72 });
    this.edges = new THREE.Group();
    this.obstacles = new THREE.Group();
    this.group.add(this.edges, this.obstacles);

    this.bullets = instanced(
      new THREE.IcosahedronGeometry(BULLET_RADIUS, 1),
      new THREE.MeshBasicMaterial({ color: 0xfff6a0 }),
      bullets,
    );
    const gem = new THREE.OctahedronGeometry(PICKUP_SIZE / 2);
    this.pickups = {};
    for (const [kind, color] of Object.entries(PICKUP_COLORS)) {
      this.pickups[kind] = instanced(gem, new THREE.MeshLambertMaterial({ color, emissive: color, emissiveIntensity: 0.4 }), pickups);
    }
    // Floor markers: flat magenta discs, unlit, for checking the registration against the video.
    this.markers = instanced(
      new THREE.CircleGeometry(1, 32),
      new THREE.MeshBasicMaterial({ color: 0xff00ff }),
      markers,
    );
    // Rings (from 3/4 of the radius out) around floor points leave the video inside them visible:
    // a screenshot shows both the painted landmark and the overlay's ring around it.
    this.rings = instanced(
      new THREE.RingGeometry(RING_INNER, 1, 48),
      new THREE.MeshBasicMaterial({ color: 0xff00ff }),
      markers,
    );
    this.group.add(this.bullets, this.markers, this.rings, ...Object.values(this.pickups));
    this.pickupCounts = Object.fromEntries(Object.keys(PICKUP_COLORS).map((k) => [k, 0]));
    this.m = new THREE.Matrix4();
    this.r = new THREE.Matrix4();
  }

  /** Arena bounds {x_min, y_min, x_max, y_max}: a low wall strip along each edge. */
  setBounds(b) {
    this.edges.clear();
    const w = b.x_max - b.x_min;
    const h = b.y_max - b.y_min;
    const strips = [
      [b.x_min + w / 2, b.y_min, w + EDGE_WIDTH, EDGE_WIDTH],
      [b.x_min + w / 2, b.y_max, w + EDGE_WIDTH, EDGE_WIDTH],
      [b.x_min, b.y_min + h / 2, EDGE_WIDTH, h + EDGE_WIDTH],
      [b.x_max, b.y_min + h / 2, EDGE_WIDTH, h + EDGE_WIDTH],
    ];
    for (const [x, y, sx, sy] of strips) {
      const mesh = new THREE.Mesh(this.box, this.edgeMaterial);
      mesh.position.set(x, y, EDGE_HEIGHT / 2);
      mesh.scale.set(sx, sy, EDGE_HEIGHT);
      this.edges.add(mesh);
    }
  }

  /**
   * Obstacles: [{shape: 'box', x, y, size_x, size_y, height, yaw} | {shape: 'cylinder', x, y,
   * radius, height}] (metres, radians).
   */
  setObstacles(list) {
    this.obstacles.clear();
    for (const o of list) {
      const round = o.shape === 'cylinder';
      const mesh = new THREE.Mesh(round ? this.cylinder : this.box, this.obstacleMaterial);
      mesh.position.set(o.x, o.y, o.height / 2);
      if (round) mesh.scale.set(o.radius, o.radius, o.height);
      else mesh.scale.set(o.size_x, o.size_y, o.height);
      mesh.rotation.z = o.yaw ?? 0;
      this.obstacles.add(mesh);
    }
  }

  /**
   * Bullets: [{x, y}] at `height` above the floor (metres). Those within `near` metres of the
   * camera position `eye` [x, y] are not drawn: a bullet leaving the gun would fill the view.
   */
  setBullets(list, height = 0.05, eye = null, near = 0.15) {
    const capacity = this.bullets.instanceMatrix.count;
    let n = 0;
    for (let i = 0; i < list.length && n < capacity; i += 1) {
      const b = list[i];
      if (eye && Math.hypot(b.x - eye[0], b.y - eye[1]) < near) continue;
      this.bullets.setMatrixAt(n, this.m.makeTranslation(b.x, b.y, b.z ?? height));
      n += 1;
    }
    this.bullets.count = n;
    this.bullets.instanceMatrix.needsUpdate = true;
  }

  /** Pickups: [{kind, x, y}], spinning and bobbing with time t (seconds). */
  setPickups(list, t) {
    for (const kind in this.pickupCounts) this.pickupCounts[kind] = 0;
    for (let i = 0; i < list.length; i += 1) {
      const p = list[i];
      const mesh = this.pickups[p.kind] ?? this.pickups.health;
      const kind = this.pickups[p.kind] ? p.kind : 'health';
      const index = this.pickupCounts[kind];
      if (index >= mesh.instanceMatrix.count) continue;
      this.pickupCounts[kind] = index + 1;
      const z = PICKUP_SIZE * (0.9 + 0.25 * Math.sin(3 * t + i));
      this.m.makeTranslation(p.x, p.y, z).multiply(this.r.makeRotationZ(2 * t + i));
      mesh.setMatrixAt(index, this.m);
    }
    for (const kind in this.pickups) {
      this.pickups[kind].count = this.pickupCounts[kind];
      this.pickups[kind].instanceMatrix.needsUpdate = true;
    }
  }

  /** Floor markers: [[x, y, radius]] (metres), flat on the floor; discs, or rings. */
  setMarkers(list, { rings = false } = {}) {
    const [mesh, other] = rings ? [this.rings, this.markers] : [this.markers, this.rings];
    const n = Math.min(list.length, mesh.instanceMatrix.count);
    for (let i = 0; i < n; i += 1) {
      const [x, y, radius = 0.015] = list[i];
      this.m.makeTranslation(x, y, 0).multiply(this.r.makeScale(radius, radius, 1));
      mesh.setMatrixAt(i, this.m);
    }
    mesh.count = n;
    mesh.instanceMatrix.needsUpdate = true;
    other.count = 0;
  }
}
