// Small DOM and HTTP helpers shared by the pages. Text always goes in as textContent.

export const $ = (id) => document.getElementById(id);

/**
 * An element with text (never parsed as markup) and optional attributes and children.
 * @template {keyof HTMLElementTagNameMap} K
 * @param {K} tag
 * @param {string | number} [text]
 * @param {Object<string, string>} [attrs]
 * @param {Node[]} [children]
 * @returns {HTMLElementTagNameMap[K]}
 */
export function el(tag, text = '', attrs = {}, children = []) {
  const node = document.createElement(tag);
  if (text !== '') node.textContent = String(text);
  for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
  node.append(...children);
  return node;
}

/** POST a JSON body; resolves to {ok, status, body} (body {} when the answer is not JSON). */
export async function postJson(path, body = {}) {
  const response = await fetch(path, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify(body),
  });
  return { ok: response.ok, status: response.status, body: await response.json().catch(() => ({})) };
}

/** GET JSON; {ok, status, body}, or {ok: false, status: 0} when the server cannot be reached. */
export async function getJson(path) {
  try {
    const response = await fetch(path, { cache: 'no-store' });
    return { ok: response.ok, status: response.status, body: await response.json().catch(() => ({})) };
  } catch {
    return { ok: false, status: 0, body: {} };
  }
}
