// The operator page: a login form until signed in; the session is an HttpOnly cookie.

const show = (id, visible) => { document.getElementById(id).hidden = !visible; };

async function refresh() {
  const response = await fetch("/api/operator/session");
  const state = await response.json();
  show("no-password", !state.enabled);
  show("login", state.enabled && !state.operator);
  show("console", state.enabled && state.operator);
}

async function post(path, body) {
  return fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body ?? {}),
  });
}

document.getElementById("login").addEventListener("submit", async (event) => {
  event.preventDefault();
  const field = document.getElementById("password");
  const response = await post("/api/operator/login", { password: field.value });
  field.value = "";
  const error = document.getElementById("login-error");
  error.textContent = response.ok ? "" : (await response.json()).error;
  await refresh();
});

document.getElementById("logout").addEventListener("click", async () => {
  await post("/api/operator/logout");
  await refresh();
});

refresh();
