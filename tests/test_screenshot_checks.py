"""The screenshots' checks refuse a picture of a broken product and pass a working one."""

from __future__ import annotations

from scripts.screenshot_checks import (
    FIGURES,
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
    number,
)

GOOD_CAMERA = ["top", "ok", "29.8", "38 ms", "3", "3"]
ROBOTS = ["robot1", "robot2"]


def robot_row(name: str, source: str = "camera", link: str = "connected") -> list[str]:
    """A row of the console's Robots table."""
    return [name, "0.412", "-0.100", "12.5", source, "0.04 s", link, "4 ms", "–", "p-1"]


def checks(refusals: list[Refusal]) -> list[str]:
    """Which checks refused."""
    return [r.check for r in refusals]


def test_numbers_are_read_as_the_page_shows_them() -> None:
    assert number("29.8") == 29.8
    assert number("541 ms") == 541
    assert number("-0.25") == -0.25
    assert number("–") is None


def test_a_camera_at_its_rate_and_on_time_passes() -> None:
    assert check_cameras([GOOD_CAMERA], fps=30) == []
    # The rate may dip a little below the configured one, not more.
    assert check_cameras([["top", "ok", "27.0", "99 ms", "0", "3"]], fps=30) == []


def test_the_broken_consoles_of_the_old_pictures_are_refused() -> None:
    # docs/demo-operator.png: fps 0.0, 541 ms; docs/operator.png: 5.0 fps, 882 ms.
    stalled = check_cameras([["top", "ok", "0.0", "541 ms", "0", "3"]], fps=30)
    assert checks(stalled) == ["camera fps", "camera latency"]
    assert "0.0 fps, configured 30 fps" in str(stalled[0])
    slow = check_cameras([["top", "ok", "5.0", "882 ms", "144", "3"]], fps=30)
    assert checks(slow) == ["camera fps", "camera latency"]
    assert checks(check_cameras([["top", "ok", "26.9", "100 ms", "0", "3"]], fps=30)) == [
        "camera fps",
        "camera latency",
    ]


def test_a_camera_that_is_not_ok_or_missing_is_refused() -> None:
    offline = check_cameras([["top", "offline", "0.0", "0 ms", "0", "0"]], fps=30)
    assert checks(offline)[0] == "camera status"
    assert "'offline'" in str(offline[0])
    assert checks(check_cameras([], fps=30)) == ["camera"]
    assert checks(check_cameras([["top", "ok", "–", "– ms", "0", "0"]], fps=30)) == [
        "camera fps",
        "camera latency",
    ]


def test_robots_tracked_by_the_camera_pass() -> None:
    rows = [robot_row("robot1"), robot_row("robot2", source="fused")]
    assert check_robots(rows, ROBOTS) == []


def test_robots_on_odometry_stale_offline_or_missing_are_refused() -> None:
    rows = [robot_row("robot1", source="odometry"), robot_row("robot2", source="camera (stale)")]
    refused = check_robots(rows, ROBOTS)
    assert checks(refused) == ["robot tracking", "robot tracking"]
    assert "robot1 shows source 'odometry'" in str(refused[0])
    assert checks(check_robots([robot_row("robot1", link="offline")], ROBOTS)) == [
        "robot link",
        "robot",
    ]


def test_the_player_hud_needs_video_under_100_ms_and_no_trouble() -> None:
    assert check_player("video 42 ms · input 3 ms", "") == []
    assert checks(check_player("video 100 ms · input 3 ms", "")) == ["video latency"]
    assert checks(check_player("video – ms · input – ms", "")) == ["video latency"]
    lost = check_player("video 40 ms · input 3 ms", "Robot camera lost: reconnecting…")
    assert checks(lost) == ["player status"]
    assert "Robot camera lost" in str(lost[0])


def test_the_kiosk_refuses_no_scores_beside_a_game_count() -> None:
    # docs/demo-kiosk.png: "No scores yet" and Games 1.
    assert checks(check_kiosk(empty_shown=True, games_text="1", board_rows=0)) == ["kiosk"]
    assert '"No scores" beside 1 games' in str(check_kiosk(True, "1", 0)[0])
    assert checks(check_kiosk(empty_shown=False, games_text="3", board_rows=0)) == ["kiosk"]
    assert check_kiosk(empty_shown=False, games_text="3", board_rows=2) == []


def test_pictures_of_the_game_wait_for_a_running_game() -> None:
    assert check_game("running") == []
    assert [str(r) for r in check_game("over")] == ["game: the game is 'over', not running"]


def test_a_page_that_lost_its_connection_is_refused() -> None:
    assert check_link("console link", "connected") == []
    assert [str(r) for r in check_link("console link", "disconnected")] == [
        "console link: the page shows 'disconnected'"
    ]
    reconnecting = check_kiosk(False, "3", 2, link="offline")
    assert checks(reconnecting) == ["kiosk link"]


def test_the_player_view_needs_the_robots_video_and_zombies_in_it() -> None:
    assert check_view(zombies_in_view=4, frames_drawn=120) == []
    assert checks(check_view(zombies_in_view=2, frames_drawn=120)) == ["zombies"]
    assert "2 in view, not 3 or more" in str(check_view(2, 120)[0])
    assert checks(check_view(zombies_in_view=5, frames_drawn=0)) == ["robot video"]


def test_the_kiosk_board_shows_every_registered_nickname_with_a_real_score() -> None:
    rows = [["Ada", "1250"], ["Grace", "40"], ["zed", "10"]]
    assert check_board(rows, ["Ada", "Grace"]) == []
    missing = check_board(rows, ["Ada", "Alan"])
    assert [str(r) for r in missing] == ["board: 'Alan' is not on the board"]
    # A registered game that scored nothing is not a picture of a game anybody played.
    assert checks(check_board([["Ada", "0"], ["zed", "10"]], ["Ada"])) == ["board"]
    assert checks(check_board([], ["Ada"])) == ["board", "board"]


def test_robots_with_old_poses_or_slow_round_trips_are_refused() -> None:
    # docs/demo-operator.png's robots: odometry, seconds old, 546 ms round trips.
    row = robot_row("robot1")
    row[5], row[7] = "1.2 s", "546 ms"
    refused = check_robots([row, robot_row("robot2")], ROBOTS)
    assert checks(refused) == ["robot age", "robot rtt"]
    assert "robot1's pose is 1.2 s old" in str(refused[0])
    assert "546 ms, not under 100 ms" in str(refused[1])
    fresh = robot_row("robot1")
    fresh[5] = "0.2 s"
    assert check_robots([fresh, robot_row("robot2")], ROBOTS) == []


def test_the_console_shows_everyone_playing() -> None:
    def player(state: str, browser: str = "connected") -> list[str]:
        return ["p-1", "robot1", browser, "127.0.0.1", "03:52:48 · ready", "5", "3", "120", state]

    assert check_players([player("ready"), player("playing")]) == []
    frozen = check_players([player("frozen (pose_stale)"), player("ready")])
    assert [str(r) for r in frozen] == ["player state: p-1 on robot1 is 'frozen (pose_stale)'"]
    assert checks(check_players([player("out (lives)")])) == ["player state"]
    assert checks(check_players([])) == ["players"]
    away = check_players([player("ready", browser="away")])
    assert [str(r) for r in away] == ["player browser: p-1's browser is 'away'"]


def test_the_console_video_streams_on_time() -> None:
    # From the capture: the simulated phone camera's own 100 ms are in it.
    caption = "frame 120 · x 0.100 m · y -0.400 m · yaw 90.0° · latency 164 ms"
    assert check_console_video(caption, "robot1's camera: streaming") == []
    late = check_console_video(caption.replace("164 ms", "200 ms"), "robot1's camera: streaming")
    assert checks(late) == ["console video latency"]
    assert checks(check_console_video("", "Connecting to robot1's camera…")) == [
        "console video",
        "console video latency",
    ]


def test_the_figures_a_busy_machine_gets_wrong_are_told_apart() -> None:
    # What `--rehearse` notes and passes; what the pages show is never passed.
    assert {"camera fps", "video latency", "robot age"} <= FIGURES
    assert not {"game", "kiosk", "board", "zombies", "player state", "console link"} & FIGURES


def test_the_console_is_taken_with_zombies_on_the_floor() -> None:
    assert check_floor(4) == []
    assert [str(r) for r in check_floor(0)] == ["zombies: none on the floor now (between rounds)"]
