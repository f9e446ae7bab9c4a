// What the replay console and the replayed player view show alike of GET /api/replay.
import { el } from '../shared/common.js';
import { clock } from './logic.js';

/**
 * The position text, the play button's word and the speed (the options filled once).
 * @param {{paused: boolean, position_s: number, duration_s: number, speed: number, speeds: number[]}} state
 * @param {{play: HTMLElement, position: HTMLElement, speed: HTMLSelectElement}} parts
 */
export function showReplayState(state, { play, position, speed }) {
  play.textContent = state.paused ? 'Play' : 'Pause';
  position.textContent = `${clock(state.position_s)} / ${clock(state.duration_s)}`;
  if (speed.options.length === 0) {
    for (const s of state.speeds) speed.append(el('option', `${s}×`, { value: String(s) }));
  }
  speed.value = String(state.speed);
}
