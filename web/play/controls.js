// The player's controls wired to the DOM: keyboard, gamepad (polled every animation frame), an
// on-screen touch joystick and fire button (Pointer Events). Drive input leaves at a fixed 20 Hz
// through `onDrive(left, right)` (rad/s); `onFire()` on Space, a click on the view, the gamepad's
// A or right trigger, or the fire button. A hidden tab or a lost focus releases everything and
// sends one stop. `createControls` returns the function that removes every listener.
import {
  DRIVE_KEYS,
  FIRE_KEYS,
  IDLE,
  axesFromJoystick,
  axesFromKeys,
  combineAxes,
  readGamepad,
  wheelSpeeds,
} from './input.js';

export function createControls({
  onDrive,
  onFire,
  view, // element whose clicks fire
  joystick, // element: the touch joystick's base (its first child is the knob), optional
  fireButton, // element, optional
  maxWheel = 10,
  hz = 20,
  win = window,
  doc = document,
}) {
  const pressed = new Set();
  /** @type {{forward: number, turn: number}} */
  let stick = IDLE;
  let stickPointer = null;
  let pad = { forward: 0, turn: 0, fire: false };
  let padFired = false;
  let active = doc.visibilityState !== 'hidden';
  const cleanups = [];

  const listen = (target, type, fn, options) => {
    if (!target) return;
    target.addEventListener(type, fn, options);
    cleanups.push(() => target.removeEventListener(type, fn, options));
  };

  const release = () => {
    pressed.clear();
    stick = IDLE;
    stickPointer = null;
    if (joystick?.firstElementChild) joystick.firstElementChild.style.transform = '';
  };

  const stopRobot = () => {
    release();
    onDrive(0, 0);
  };

  listen(win, 'keydown', (event) => {
    if (DRIVE_KEYS.has(event.code)) {
      pressed.add(event.code);
      event.preventDefault();
    } else if (FIRE_KEYS.has(event.code)) {
      event.preventDefault();
      if (!event.repeat) onFire();
    }
  });
  listen(win, 'keyup', (event) => pressed.delete(event.code));
  listen(win, 'blur', () => {
    active = false;
    stopRobot();
  });
  listen(win, 'focus', () => {
    active = doc.visibilityState !== 'hidden';
  });
  listen(doc, 'visibilitychange', () => {
    active = doc.visibilityState !== 'hidden';
    if (!active) stopRobot();
  });
  listen(view, 'click', () => onFire());

  const moveStick = (event) => {
    if (event.pointerId !== stickPointer) return;
    const box = joystick.getBoundingClientRect();
    const radius = box.width / 2;
    if (!(radius > 0)) return; // hidden (not a touch screen)
    const dx = event.clientX - (box.left + radius);
    const dy = event.clientY - (box.top + radius);
    stick = axesFromJoystick(dx, dy, radius);
    const knob = joystick.firstElementChild;
    if (knob) knob.style.transform = `translate(${-stick.turn * radius}px, ${-stick.forward * radius}px)`;
  };
  const endStick = (event) => {
    if (event.pointerId !== stickPointer) return;
    release(); // a lifted or cancelled touch lets go of the joystick
  };
  listen(joystick, 'pointerdown', (event) => {
    stickPointer = event.pointerId;
    try {
      joystick.setPointerCapture(event.pointerId); // keep the stick while the finger slides off
    } catch {
      // not an active pointer (a synthetic event): the stick works without capture
    }
    moveStick(event);
    event.preventDefault();
  });
  listen(joystick, 'pointermove', moveStick);
  listen(joystick, 'pointerup', endStick);
  listen(joystick, 'pointercancel', endStick);
  listen(joystick, 'lostpointercapture', endStick);
  listen(fireButton, 'pointerdown', (event) => {
    event.preventDefault();
    onFire();
  });

  // The gamepad is polled every animation frame; its fire fires on the press, not while held.
  let frame = 0;
  const poll = () => {
    const pads = win.navigator.getGamepads?.() ?? [];
    pad = { forward: 0, turn: 0, fire: false };
    for (const p of pads) {
      if (p?.connected) {
        pad = readGamepad(p);
        break;
      }
    }
    if (pad.fire && !padFired && active) onFire();
    padFired = pad.fire;
    frame = win.requestAnimationFrame(poll);
  };
  frame = win.requestAnimationFrame(poll);
  cleanups.push(() => win.cancelAnimationFrame(frame));

  // Drive at a fixed rate while the page is active: also the watchdog's heartbeat.
  const timer = win.setInterval(() => {
    if (!active) return;
    const { left, right } = wheelSpeeds(combineAxes(axesFromKeys(pressed), pad, stick), maxWheel);
    onDrive(left, right);
  }, 1000 / hz);
  cleanups.push(() => win.clearInterval(timer));

  return () => {
    for (const cleanup of cleanups.splice(0)) cleanup();
    release();
  };
}
