// The game server's wire format (arena/game/snapshot.py) to what the view draws. Pure; the
// per-snapshot rows are written into reused objects (30 snapshots a second, no garbage).

const STATE_NAMES = { spawn: 'spawn', walk: 'walk', attack: 'attack', dying: 'dead' };

/** The static world sent once on join: bounds, obstacles, kind and state names. */
export function worldFromSnapshot(world) {
  const obstacles = (world.obstacles ?? []).map((o) => {
    const [x, y] = o.position;
    if (o.type === 'cylinder') return { shape: 'cylinder', x, y, radius: o.size / 2, height: o.height };
    return { shape: 'box', x, y, size_x: o.size[0], size_y: o.size[1], height: o.height };
  });
  return {
    bounds: world.bounds,
    obstacles,
    kinds: (world.zombie_kinds ?? []).map((k) => k.name),
    states: (world.zombie_states ?? []).map((s) => STATE_NAMES[s] ?? s),
  };
}

function rows(out, n, make) {
  while (out.length < n) out.push(make());
  out.length = n;
  return out;
}

/** Zombie columns {id, kind, state, x, y, heading, phase} -> rows [{id, kind, state, x, y, yaw, phase}]. */
export function zombieRows(cols, world, out = []) {
  const n = cols?.id?.length ?? 0;
  rows(out, n, () => ({ id: 0, kind: '', state: '', x: 0, y: 0, yaw: 0, phase: 0 }));
  for (let i = 0; i < n; i += 1) {
    const row = out[i];
    row.id = cols.id[i];
    row.kind = world.kinds[cols.kind[i]] ?? 'walker';
    row.state = world.states[cols.state[i]] ?? 'walk';
    row.x = cols.x[i];
    row.y = cols.y[i];
    row.yaw = cols.heading[i];
    row.phase = cols.phase?.[i] ?? 0;
  }
  return out;
}

/** Bullet columns {id, x, y, heading} -> rows [{x, y}]. */
export function bulletRows(cols, out = []) {
  const n = cols?.id?.length ?? 0;
  rows(out, n, () => ({ x: 0, y: 0 }));
  for (let i = 0; i < n; i += 1) {
    out[i].x = cols.x[i];
    out[i].y = cols.y[i];
  }
  return out;
}
