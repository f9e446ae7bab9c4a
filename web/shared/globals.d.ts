// What the pages leave on `window` for the browser tests (tests/*.py read them with evaluate).
interface Window {
  arenaConsole?: object;
  arenaVideo?: object;
  arenaPlayer?: object;
  arenaReplay?: object;
  harness?: any;
}
