"""`python scripts/screenshots.py [--out docs] [--rehearse]`: the docs' screenshots, from the demo.

Runs `arena demo --bots 1` in-process (its data in a throwaway directory, a longer game:
GAME_LINES) and plays it in headless Chromium (Debian's, through Playwright) as people would:
the operator signs in to the console; a player's phone presses Start and Ready and plays beside
the bot; the player view is taken once zombies are on the robot's video, the console once every
figure on it is right, the home page on a second phone while the game runs; the operator stops
the game, the phone goes to /register by itself and puts a nickname on the board; the kiosk shows
it. A game that ends before its pictures are taken is registered all the same and the next game
is played for the rest (at most GAMES). Before each picture it checks the figures on screen
(`scripts/screenshot_checks.py`); a check that does not pass within SETTLE_S refuses: the
command exits 1 naming the check, no picture is written, and the pages as they were then are
left beside the server's log in the run folder it printed first. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import shutil
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import aiohttp  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402
from playwright.async_api import Browser, Page, async_playwright  # noqa: E402
from playwright.async_api import Error as PlaywrightError  # noqa: E402

from arena.cli.demo_run import running_demo  # noqa: E402
from arena.cli.serve import event_loop_factory  # noqa: E402
from arena.sim.demo.live import OVERHEAD_FPS, DemoOptions  # noqa: E402
from arena.sim.ports import free_port_block  # noqa: E402
from scripts.screenshot_checks import (  # noqa: E402
    FIGURES,
    MIN_ZOMBIES_IN_VIEW,
    Refusal,
    check_board,
    check_cameras,
    check_console_video,
    check_floor,
    check_game,
    check_kiosk,
    check_link,
    check_player,
    check_players,
    check_robots,
    check_view,
)
from tests.browser import CHROMIUM_ARGS, chromium_path  # noqa: E402
from tests.pg import make_temp_root  # noqa: E402

SETTLE_S = 90.0  # how long the figures may take to come right on a slow machine
PLAYER_VIEW_S = 180.0  # the player view's wait (3 zombies in the video took 73 s at load 16)
GAMES = 3  # games played at most for the pictures of a running game
# A game that outlasts its pictures: a player standing still among the zombies loses a life at
# most every 12 s: a minute or more (20 s or so at the defaults, 3 lives and 2 s).
GAME_LINES = ("lives = 5", "invulnerable_s = 12")
NICKNAMES = ("Ada", "Grace", "Alan")  # one per game played, in turn
PLAYER = {"width": 960, "height": 540}  # a phone held sideways
PLAYER_AWAY = {"width": 240, "height": 135}  # while other pages are read: software WebGL is dear
PHONE = {"width": 412, "height": 860}
LAPTOP = {"width": 1440, "height": 900}
TV = {"width": 1920, "height": 1080}
GAME_PICTURES = ("player-view.png", "operator.png", "demo-overhead.jpg", "demo-home.png")
PICTURES = (*GAME_PICTURES, "kiosk.png")
REGISTER_WAIT_S = 15.0  # after the game over, before the script sends the phone to /register
FIRE_EVERY_S = 2.0
FACING_RAD = 0.35  # the nearest zombie within 20 degrees of the heading: no turning
TURN_S = 0.25  # one turn toward it, then the video is looked at again  # the player shoots now and then: bullets in the picture, zombies left to see

_TABLE = """(id) => [...document.querySelectorAll(`#${id} tbody tr`)]
  .map((tr) => [...tr.cells].map((td) => td.textContent.trim()))"""
# The zombies standing in the robot's video now (projected with the view's own camera, 10 cm up),
# the video frames drawn so far, and the bearing of the nearest zombie from the robot's heading
# (radians, left positive; null without one).
_IN_VIEW = """() => {
  const view = window.arenaPlayer?.player?.view;
  if (!view?.view) return { zombies: 0, frames: 0, bearing: null };
  const m = view.camera.matrixWorldInverse.elements;
  const p = view.camera.projectionMatrix.elements;
  const times = (e, v) => [0, 1, 2, 3].map((r) => e[r] * v[0] + e[4 + r] * v[1] + e[8 + r] * v[2] + e[12 + r] * v[3]);
  const { x, y, yaw } = view.pose;
  let zombies = 0;
  let nearest = null;
  for (const z of view.zombies.records.values()) {
    if (z.state === 'dead') continue;
    const c = times(p, times(m, [z.x, z.y, 0.1, 1]));
    if (c[3] > 0 && Math.abs(c[0] / c[3]) < 0.9 && Math.abs(c[1] / c[3]) < 0.9) zombies += 1;
    const range = Math.hypot(z.x - x, z.y - y);
    if (nearest === null || range < nearest.range) {
      const turn = Math.atan2(z.y - y, z.x - x) - yaw;
      nearest = { range, bearing: Math.atan2(Math.sin(turn), Math.cos(turn)) };
    }
  }
  return { zombies, frames: view.shownSeq + 1, bearing: nearest?.bearing ?? null };
}"""
_BOARD = """() => [...document.querySelectorAll('#boards .board li:not(.none)')]
  .map((li) => [li.querySelector('.name')?.textContent ?? '', li.querySelector('.points')?.textContent ?? ''])"""


class Refused(Exception):
    """A picture would show a broken product; the refusals say what the page showed."""

    def __init__(self, what: str, refusals: list[Refusal]) -> None:
        """Keep the refusals of the picture `what`."""
        super().__init__(f"{what}: " + "; ".join(str(r) for r in refusals))
        self.refusals = refusals


class GameEnded(Exception):
    """The game ended before the picture `what` of it was taken: the next game is played."""


def say(text: str) -> None:
    """One line of progress on stderr, with the time since the start."""
    print(f"screenshots: {time.monotonic() - _STARTED:6.1f} s: {text}", file=sys.stderr, flush=True)


_STARTED = time.monotonic()
REHEARSAL_WAIT_S = 10.0


@dataclass
class Rehearsal:
    """`--rehearse`: whether it is on, and the figures' refusals noted so far (the flow went on)."""

    on: bool = False
    noted: list[str] = field(default_factory=list)


REHEARSAL = Rehearsal()


async def settle(
    what: str, check: Callable[[], Awaitable[list[Refusal]]], timeout_s: float = SETTLE_S
) -> None:
    """Until `check()` finds nothing to refuse; `Refused` with its last findings after `timeout_s`.

    What it still waits for is printed every 10 s, so a slow run says why it is slow. Rehearsing
    (`REHEARSAL`), figures a busy machine gets wrong are noted after REHEARSAL_WAIT_S and passed.
    """
    refusals: list[Refusal] = []
    loop = asyncio.get_running_loop()
    began = said = loop.time()
    try:
        async with asyncio.timeout(timeout_s):
            while refusals := await check():
                figures_only = all(r.check in FIGURES for r in refusals)
                if REHEARSAL.on and figures_only and loop.time() - began >= REHEARSAL_WAIT_S:
                    REHEARSAL.noted.extend(f"{what}: {r}" for r in refusals)
                    say(f"{what}: rehearsal: would refuse: " + "; ".join(map(str, refusals)))
                    return
                if loop.time() - said >= 10:
                    said = loop.time()
                    say(f"{what}: waiting: " + "; ".join(str(r) for r in refusals))
                await asyncio.sleep(0.5)
    except TimeoutError:
        raise Refused(what, refusals) from None


async def settle_shot(
    what: str,
    check: Callable[[], Awaitable[list[Refusal]]],
    shoot: Callable[[], Awaitable[None]],
    timeout_s: float = SETTLE_S,
) -> None:
    """`settle`, the picture, then `check()` again: the figures move while a picture is taken (a
    camera latency read at 98 ms was 116 ms in the picture), so a picture counts only when the
    checks pass on both sides of it; otherwise it is taken again."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        await settle(what, check, max(1.0, deadline - loop.time()))
        await shoot()
        after = await check()
        if not after or (REHEARSAL.on and all(r.check in FIGURES for r in after)):
            return
        if loop.time() >= deadline:
            raise Refused(f"{what} (after the picture)", after)
        say(f"{what}: changed during the picture, again: " + "; ".join(map(str, after)))


async def _text(page: Page, selector: str) -> str:
    """The text of `selector` on `page` now, "" when it is not there (the page moved on)."""
    try:
        return (await page.locator(selector).first.text_content(timeout=2000) or "").strip()
    except PlaywrightError:
        return ""


async def _visible(page: Page, selector: str) -> bool:
    """Whether `selector` is on screen now (False while the page navigates)."""
    try:
        return await page.locator(selector).first.is_visible()
    except PlaywrightError:
        return False


def _path(page: Page) -> str:
    """The page's path ("/play"), without the origin."""
    return "/" + page.url.split("://", 1)[-1].partition("/")[2].partition("?")[0]


async def _face(phone: Page, bearing: float | None) -> None:
    """Turn the robot a little toward the nearest zombie (`bearing`, radians, left positive)."""
    if bearing is None or abs(bearing) < FACING_RAD:
        return
    key = "ArrowLeft" if bearing > 0 else "ArrowRight"
    await phone.keyboard.down(key)
    try:
        await asyncio.sleep(TURN_S)
    finally:
        await phone.keyboard.up(key)


class Session:
    """The demo and the browsers that play it; each method takes one picture or one step."""

    def __init__(
        self, demo: Any, http: aiohttp.ClientSession, browser: Browser, scratch: Path
    ) -> None:
        """Nothing opened yet."""
        self.sim = demo.sim
        self.base = demo.sim.base_url
        self.fps = float(demo.sim.config.cameras[0].fps or OVERHEAD_FPS)
        self.robots = [r.name for r in demo.sim.config.robots]
        self.http = http
        self.browser = browser
        self.scratch = scratch
        self.pages: dict[str, Page] = {}
        self.taken: set[str] = set()
        self.nicknames: list[str] = []
        self.players: list[list[str]] = []  # the console's Players table, last read in a game
        self.robot = self.robots[0]  # the player's, once seated

    async def open(self, name: str, viewport: dict[str, int]) -> Page:
        """A page in a context of its own (its own cookies): one device."""
        context = await self.browser.new_context(viewport=viewport)  # type: ignore[arg-type]
        page = await context.new_page()
        self.pages[name] = page
        return page

    async def game(self) -> dict[str, Any]:
        """`GET /api/game` ({} while the game is starting)."""
        async with self.http.get(f"{self.base}/api/game") as response:
            return dict(await response.json()) if response.status == 200 else {}

    async def state(self) -> str:
        """The game's state now ("lobby", "countdown", "running", "over")."""
        return str((await self.game()).get("state", "starting"))

    async def shoot(self, page: Page, name: str) -> None:
        """Save `page` as `name` in the scratch folder."""
        await page.screenshot(path=str(self.scratch / name))
        self.taken.add(name)
        say(f"{name} taken")

    # ----- the operator ------------------------------------------------------------------------

    async def sign_in(self) -> None:
        """The operator's console, signed in."""
        console = await self.open("operator", LAPTOP)
        await console.goto(f"{self.base}/operator")
        await console.fill("#password", self.sim.password)
        await console.press("#password", "Enter")
        await console.wait_for_selector("#console:not([hidden])")

    async def console_view(self) -> None:
        """The console during the game, the player's robot on its video: connected, the camera at
        rate and on time, every robot tracked by the camera, nobody frozen or out; the whole page,
        then one frame of the overhead camera."""
        console = self.pages["operator"]
        await console.select_option("#video-robot", self.robot)

        async def green() -> list[Refusal]:
            game = await self._running("operator console")
            game += check_floor(int((await self.game()).get("zombies", 0)))
            link = check_link("console link", await _text(console, "#socket-status"))
            cameras = check_cameras(await console.evaluate(_TABLE, "cameras"), self.fps)
            robots = check_robots(await console.evaluate(_TABLE, "robots"), self.robots)
            players = check_players(self.players)
            video = check_console_video(
                await _text(console, "#video-caption"), await _text(console, "#video-status")
            )
            return game + link + cameras + robots + players + video

        async def shoot() -> None:
            await console.screenshot(path=str(self.scratch / "operator.png"), full_page=True)

        await settle_shot("operator console", green, shoot)
        self.taken.add("operator.png")
        say("operator.png taken")
        async with self.http.get(f"{self.sim.overhead.url}/shot.jpg") as response:
            jpeg = np.frombuffer(await response.read(), np.uint8)
        frame = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
        if frame is None:
            raise Refused("overhead frame", [Refusal("camera", "/shot.jpg is not a JPEG")])
        half = cv2.resize(frame, (960, 540), interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(self.scratch / "demo-overhead.jpg"), half)
        self.taken.add("demo-overhead.jpg")

    async def _running(self, what: str) -> list[Refusal]:
        """Nothing while the game runs; GameEnded once it is over (no waiting brings it back)."""
        state = await self.state()
        if state == "over":
            raise GameEnded(what)
        if state == "running":
            self.players = await self.pages["operator"].evaluate(_TABLE, "players")
        return check_game(state)

    # ----- the player --------------------------------------------------------------------------

    async def join(self) -> Page:
        """The player's phone presses Start (again after a refusal) and Ready: on /play, the game
        running."""
        phone = self.pages.get("player") or await self.open("player", PLAYER)
        await phone.set_viewport_size(PLAYER)  # type: ignore[arg-type]
        await phone.goto(f"{self.base}/")

        async def seated() -> list[Refusal]:
            if await _visible(phone, "#ready"):
                return []
            if await _visible(phone, "#start:not([disabled])"):
                await phone.click("#start")
            shown = await _text(phone, "#message") or await _text(phone, "#game-title")
            return [Refusal("Start", f"the home page says {shown!r}")]

        await settle("Start", seated)
        answer = await phone.context.request.get(f"{self.base}/api/player")
        self.robot = str((await answer.json())["seat"]["robot"])
        await phone.click("#ready")
        await phone.wait_for_url("**/play")

        async def started() -> list[Refusal]:
            return check_game(await self.state())

        await settle("the game", started)
        return phone

    async def player_view(self, phone: Page) -> None:
        """The phone's view once the robot's video and zombies on it are there and the HUD shows
        nothing wrong; the player fires now and then."""
        fired = 0.0
        # The page's controls drop every key after a window blur until a focus: give it one.
        await phone.bring_to_front()

        async def playing() -> list[Refusal]:
            nonlocal fired
            if _path(phone) != "/play":
                raise GameEnded("the player view")
            running = await self._running("the player view")
            seen = await phone.evaluate(_IN_VIEW)
            hud = check_player(
                await _text(phone, ".hud-latency"), await _text(phone, ".hud-status")
            )
            view = check_view(seen["zombies"], seen["frames"])
            refusals = running + hud + view
            if refusals and seen["zombies"] < MIN_ZOMBIES_IN_VIEW:
                await _face(phone, seen["bearing"])
            elif refusals and time.monotonic() - fired >= FIRE_EVERY_S:
                fired = time.monotonic()
                await phone.keyboard.press("Space")
            return refusals

        # Zombies walk into the video in their own time; a game that ends first is played again.
        await settle_shot(
            "player view",
            playing,
            lambda: self.shoot(phone, "player-view.png"),
            timeout_s=PLAYER_VIEW_S,
        )

    async def home_view(self) -> None:
        """Another phone's home page while the game runs."""
        home = self.pages.get("home") or await self.open("home", PHONE)
        await home.goto(f"{self.base}/")

        async def shown() -> list[Refusal]:
            await self._running("the home page")
            title = await _text(home, "#game-title")
            ok = title == "Game running" and "zombies" in await _text(home, "#game-detail")
            return [] if ok else [Refusal("home", f"the home page says {title!r}")]

        await settle("home page", shown)
        await self.shoot(home, "demo-home.png")

    async def register(self, nickname: str) -> None:
        """The game ends (the operator stops it if it still runs), the phone goes to /register by
        itself and puts `nickname` on the board."""
        phone = self.pages["player"]
        if await self.state() == "running":
            # Into round 2 first: the kiosk's statistics leave out games that ended in round 1.
            try:
                await settle("round 2", self._round_two(phone))
            except Refused as slow:  # a score in round 1 is still a real one: stopped there
                say(f"{slow}: stopped in round 1")
        if await self.state() == "running":
            await self.pages["operator"].click("#act-stop")
        await settle("register page", self._on_register_page(phone))
        await phone.fill("#nickname", nickname)
        await phone.click("#submit")

        async def registered() -> list[Refusal]:
            error = await _text(phone, "#error")
            if error:
                raise Refused("registering", [Refusal("register", f"/register says {error!r}")])
            answer = await phone.context.request.get(f"{self.base}/api/player")
            last = (await answer.json()).get("last_game") or {}
            if not last.get("registered"):
                return [Refusal("register", f"the last game is {last or 'none'}")]
            if _path(phone) != "/":  # Submit goes home by itself: no navigation of ours races it
                return [Refusal("register", f"the phone is still on {_path(phone)}")]
            return []

        await settle("registering", registered)
        await phone.wait_for_load_state()
        self.nicknames.append(nickname)
        say(f"{nickname} registered")

    def _round_two(self, phone: Page) -> Callable[[], Awaitable[list[Refusal]]]:
        """A check: the game is in round 2 or later, or over; meanwhile the player fires."""

        async def check() -> list[Refusal]:
            game = await self.game()
            if game.get("state") != "running" or int(game.get("round", 0)) >= 2:
                return []
            await phone.keyboard.press("Space")
            return [Refusal("round", f"round {game.get('round')}, score {game.get('score')}")]

        return check

    def _on_register_page(self, phone: Page) -> Callable[[], Awaitable[list[Refusal]]]:
        """A check: the phone on /register with the nickname's form, once the game is over."""
        over_since: float | None = None

        async def check() -> list[Refusal]:
            nonlocal over_since
            if _path(phone) == "/register" and await _visible(phone, "#nickname"):
                return []
            state = await self.state()
            if state == "over" and over_since is None:
                over_since = time.monotonic()
            # The page goes itself 3 s after the game over; one that missed it is sent there.
            if over_since is not None and time.monotonic() - over_since > REGISTER_WAIT_S:
                if _path(phone) != "/register":
                    say(
                        f"the phone stayed on {_path(phone)} after the game over: sent to /register"
                    )
                    await phone.goto(f"{self.base}/register")
                elif await _visible(phone, "#no-game"):
                    refusal = Refusal("register", "/register has no game to register")
                    raise Refused("registering", [refusal])
            return [Refusal("register", f"the game is {state!r}, the phone on {_path(phone)}")]

        return check

    # ----- the kiosk ---------------------------------------------------------------------------

    async def kiosk_view(self) -> None:
        """The kiosk, connected, with the nicknames registered on its boards."""
        kiosk = await self.open("kiosk", TV)
        await kiosk.goto(f"{self.base}/highscores")

        async def board() -> list[Refusal]:
            empty = await _visible(kiosk, "#empty")
            rows = await kiosk.evaluate(_BOARD)
            link = await kiosk.get_attribute("#link", "data-state") or ""
            return check_kiosk(empty, await _text(kiosk, "#games"), len(rows), link) + check_board(
                rows, self.nicknames
            )

        await settle_shot("kiosk", board, lambda: self.shoot(kiosk, "kiosk.png"))

    async def keep_pages(self, folder: Path) -> None:
        """Every open page as it is now, for the refusal's reader."""
        for name, page in self.pages.items():
            try:
                await page.screenshot(path=str(folder / f"refused-{name}.png"), timeout=10_000)
            except PlaywrightError as err:
                say(f"no picture of the {name} page: {err.message.splitlines()[0]}")


async def play(session: Session) -> None:
    """Take every picture: the game's in up to GAMES games, then the kiosk's."""
    await session.sign_in()
    for number in range(1, GAMES + 1):
        say(f"game {number}: joining")
        phone = await session.join()
        say(f"game {number}: running")
        try:
            if "player-view.png" not in session.taken:
                await session.player_view(phone)
            await phone.set_viewport_size(PLAYER_AWAY)  # type: ignore[arg-type]
            if "operator.png" not in session.taken:
                await session.console_view()
            if "demo-home.png" not in session.taken:
                await session.home_view()
        except GameEnded as ended:
            say(f"game {number} ended before {ended}: it is registered, the next one is played")
            # Player, Robot, ..., Lives (5), Kills, Score, State (8): why it ended.
            for row in session.players:
                say(f"  {row[1]} when last seen: lives {row[5]}, kills {row[6]}, {row[8]}")
        await session.register(NICKNAMES[number - 1])
        if session.taken >= set(GAME_PICTURES):
            break
    else:
        missing = sorted(set(GAME_PICTURES) - session.taken)
        raise Refused("games", [Refusal("game", f"{GAMES} games ended before {missing}")])
    await session.kiosk_view()


async def take(scratch: Path, root: Path, run: Path) -> None:
    """Run the demo, check every page and write the pictures into `scratch`; on a refusal the
    pages as they were go into `run`."""
    options = DemoOptions(
        robots=2, bots=1, port=free_port_block(1), data_dir=root, game_lines=GAME_LINES
    )
    async with (
        running_demo(options) as demo,
        aiohttp.ClientSession() as http,
        async_playwright() as playwright,
    ):
        say(f"the demo serves {demo.sim.base_url}")
        browser = await playwright.chromium.launch(
            executable_path=chromium_path(), headless=True, args=CHROMIUM_ARGS
        )
        session = Session(demo, http, browser, scratch)
        try:
            await play(session)
        except (Refused, PlaywrightError) as err:
            await session.keep_pages(run)
            if isinstance(err, PlaywrightError):
                raise Refused("a page", [Refusal("page", err.message.splitlines()[0])]) from None
            raise
        finally:
            await browser.close()


def main() -> int:
    """Take the screenshots into a scratch folder; only when every check passed, move them."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "docs")
    parser.add_argument(
        "--rehearse",
        action="store_true",
        help="play it all on a busy machine: the figures it would refuse are listed, not waited"
        " for, and the pictures go into the run folder only, never into --out",
    )
    args = parser.parse_args()
    REHEARSAL.on = args.rehearse
    root = make_temp_root("arena-screenshots-")  # reachable by PostgreSQL's own user
    run = Path(tempfile.mkdtemp(prefix="arena-screenshots-run-"))
    log = logging.FileHandler(run / "server.log", encoding="utf-8")
    log.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.getLogger().addHandler(log)
    logging.getLogger().setLevel(logging.INFO)
    say(f"the server's log in {run / 'server.log'}")
    try:
        with tempfile.TemporaryDirectory(prefix="arena-screenshots-out-") as scratch:
            try:
                with asyncio.Runner(loop_factory=event_loop_factory()) as runner:
                    runner.run(take(Path(scratch), root, run))
            except Refused as refused:
                print(f"screenshots: refused, nothing written: {refused}", file=sys.stderr)
                print(f"screenshots: the pages then and the server's log: {run}", file=sys.stderr)
                return 1
            out = run if args.rehearse else args.out
            out.mkdir(parents=True, exist_ok=True)
            for name in PICTURES:
                target = out / name
                shutil.move(Path(scratch) / name, target)
                print(target)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if args.rehearse:
        noted = REHEARSAL.noted
        say(f"rehearsal: {len(noted)} figures would have been refused (nothing written to --out)")
        for line in noted:
            say(f"  {line}")
    say(f"done; the server's log: {run / 'server.log'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
