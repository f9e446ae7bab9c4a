// Game sounds generated with WebAudio (no sound files): shot, hit, zombie death, pickup, round.
// The context starts on the first user gesture (browsers require one); `muted` is remembered.
const KEY = 'arena.muted';

export class Sounds {
  constructor(storage = globalThis.localStorage) {
    this.storage = storage;
    this.muted = storage?.getItem(KEY) === '1';
    this.ctx = null;
    this.noise = null;
  }

  /** Call from a user gesture (click, key, touch): creates or resumes the audio context. */
  unlock() {
    if (!this.ctx) {
      this.ctx = new AudioContext();
      const length = this.ctx.sampleRate / 2;
      this.noise = this.ctx.createBuffer(1, length, this.ctx.sampleRate);
      const data = this.noise.getChannelData(0);
      for (let i = 0; i < length; i += 1) data[i] = Math.random() * 2 - 1;
    }
    if (this.ctx.state === 'suspended') this.ctx.resume();
  }

  toggleMute() {
    this.muted = !this.muted;
    this.storage?.setItem(KEY, this.muted ? '1' : '0');
    return this.muted;
  }

  #ready() {
    return !this.muted && this.ctx && this.ctx.state === 'running';
  }

  /** An oscillator sweeping from f0 to f1 Hz over `seconds`, with a fast decay. */
  #tone(type, f0, f1, seconds, gain = 0.2, delay = 0) {
    const { ctx } = this;
    const t = ctx.currentTime + delay;
    const osc = ctx.createOscillator();
    const amp = ctx.createGain();
    osc.type = type;
    osc.frequency.setValueAtTime(f0, t);
    osc.frequency.exponentialRampToValueAtTime(f1, t + seconds);
    amp.gain.setValueAtTime(gain, t);
    amp.gain.exponentialRampToValueAtTime(0.001, t + seconds);
    osc.connect(amp).connect(ctx.destination);
    osc.start(t);
    osc.stop(t + seconds);
  }

  /** A burst of filtered noise. */
  #burst(seconds, frequency, gain = 0.3) {
    const { ctx } = this;
    const t = ctx.currentTime;
    const src = ctx.createBufferSource();
    src.buffer = this.noise;
    const filter = ctx.createBiquadFilter();
    filter.type = 'bandpass';
    filter.frequency.value = frequency;
    const amp = ctx.createGain();
    amp.gain.setValueAtTime(gain, t);
    amp.gain.exponentialRampToValueAtTime(0.001, t + seconds);
    src.connect(filter).connect(amp).connect(ctx.destination);
    src.start(t);
    src.stop(t + seconds);
  }

  shot() {
    if (!this.#ready()) return;
    this.#burst(0.08, 2500, 0.25);
    this.#tone('square', 900, 180, 0.09, 0.08);
  }

  hit() {
    if (!this.#ready()) return;
    this.#tone('sine', 140, 40, 0.35, 0.5);
    this.#burst(0.2, 400, 0.3);
  }

  kill() {
    if (!this.#ready()) return;
    this.#tone('sawtooth', 320, 60, 0.45, 0.12);
  }

  pickup() {
    if (!this.#ready()) return;
    [523, 659, 784].forEach((f, i) => this.#tone('triangle', f, f * 1.01, 0.12, 0.15, i * 0.07));
  }

  round() {
    if (!this.#ready()) return;
    [392, 523, 392, 659].forEach((f, i) => this.#tone('square', f, f, 0.14, 0.06, i * 0.16));
  }
}
