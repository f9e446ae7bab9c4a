// One line on a page that runs without a secure context: plain http from another machine (a phone
// on the LAN at http://192.168.x.x). The browser then withholds what the player page uses, and
// what the other pages send (the operator's password, a drawing link) crosses the LAN readable.
import { el } from './common.js';

export const INSECURE_START = 'Not a secure connection (plain http): ';

/** What each page's user loses without a secure context, in their words. */
export const LOSSES = Object.freeze({
  player: 'no cross-origin isolation, no WebCodecs ImageDecoder (slower video), no Gamepad API '
    + '(controllers). Open the https:// address for the full game.',
  kiosk: 'the phones that join from this screen get plain http too: slower video and no game '
    + 'controllers. Serve https (arena init --tls) for the full game.',
  operator: 'the password and the session cookie cross the network unencrypted; anyone on it '
    + 'could read them and take the console. Open the https:// address.',
  draw: 'the drawing link and the session cross the network unencrypted; anyone on it could read '
    + 'them and drive the robots. Open the https:// address.',
});

/** @typedef {keyof typeof LOSSES} InsecurePage */

/** The line for `page`. @param {InsecurePage} page */
export function insecureText(page) {
  return INSECURE_START + LOSSES[page];
}

/**
 * Show the line for `page` when `secure` is false (default: this page's window.isSecureContext);
 * the element shown, or null. `overlay`: over a full-screen page (the player view), not in its
 * flow; `within`: appended to that element (the kiosk's footer, in its grid) instead of at the top
 * of the body. Its size is the page's `--insecure-size` (the kiosk sizes it for a TV).
 * @param {{page?: InsecurePage, secure?: boolean, overlay?: boolean, within?: HTMLElement | null}} [options]
 */
export function noteInsecureContext({
  page = 'player', secure = window.isSecureContext, overlay = false, within = null,
} = {}) {
  if (secure) return null;
  const line = el('p', insecureText(page), { id: 'insecure-context', role: 'note' });
  Object.assign(line.style, {
    margin: '0',
    padding: '0.5em 1em',
    background: '#5c4400',
    color: '#fff3c4',
    font: '600 var(--insecure-size, 0.95rem)/1.35 system-ui, sans-serif',
    textAlign: 'center',
  });
  if (overlay) {
    Object.assign(line.style, { position: 'fixed', top: '0', left: '0', right: '0', zIndex: '20', pointerEvents: 'none', opacity: '0.92' });
  }
  if (within) within.append(line);
  else document.body.prepend(line);
  return line;
}
