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

/**
 * The seek slider: it follows the replay's position, except while it is dragged (then the
 * position text shows where it would go); letting go seeks there with `seek(seconds)`.
 * @param {HTMLInputElement} slider
 * @param {HTMLElement} position
 * @param {(seconds: number) => void} seek
 * @returns {{show: (state: {position_s: number, duration_s: number}) => void}}
 */
export function seekSlider(slider, position, seek) {
  let dragging = false;
  let duration = 0;
  slider.addEventListener('input', () => {
    dragging = true;
    position.textContent = `${clock(Number(slider.value))} / ${clock(duration)}`;
  });
  slider.addEventListener('change', () => {
    dragging = false;
    seek(Number(slider.value));
  });
  return {
    show(state) {
      duration = state.duration_s;
      slider.max = String(state.duration_s);
      if (dragging) position.textContent = `${clock(Number(slider.value))} / ${clock(duration)}`;
      else slider.value = String(state.position_s);
    },
  };
}
