// One line on a page that runs without a secure context: plain http from another machine (a phone
// on the LAN at http://192.168.x.x). The browser then withholds what the player page uses.
import { el } from './common.js';

export const INSECURE_TEXT = 'Not a secure connection (plain http): no cross-origin isolation, '
  + 'no WebCodecs ImageDecoder (slower video), no Gamepad API (controllers). '
  + 'Open the https:// address for the full game.';

/** Show the line when `secure` is false (default: this page's window.isSecureContext); the
 * element shown, or null. `overlay`: over a full-screen page (the player view), not in its flow. */
export function noteInsecureContext({ secure = window.isSecureContext, overlay = false } = {}) {
  if (secure) return null;
  const line = el('p', INSECURE_TEXT, { id: 'insecure-context', role: 'note' });
  Object.assign(line.style, {
    margin: '0',
    padding: '0.5rem 1rem',
    background: '#5c4400',
    color: '#fff3c4',
    font: '600 0.95rem/1.35 system-ui, sans-serif',
    textAlign: 'center',
  });
  if (overlay) {
    Object.assign(line.style, { position: 'fixed', top: '0', left: '0', right: '0', zIndex: '20', pointerEvents: 'none', opacity: '0.92' });
  }
  document.body.prepend(line);
  return line;
}
