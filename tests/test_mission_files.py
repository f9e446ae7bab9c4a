"""Mission files (CSV, JSON, Excel): good files load, bad rows are refused with file, row, reason."""

from __future__ import annotations

import json

import pytest

from arena.missions.files import (
    Area,
    MissionFileError,
    Waypoint,
    agent_references,
    load_mission,
    read_mission_file,
)
from tests.upload_kit import xlsx

AGENTS = agent_references([("ide1202", 1), ("ide1203", 2), ("ide1204", 3)])
AREA = Area(0.0, 0.0, 2.0, 1.5)


def test_csv_loads_paths_per_agent_by_id_or_name() -> None:
    data = b"agent,x,y,t\n1,0.1,0.2,0\n1,0.3,0.2,2.5\n\nide1203,1.0,1.0,\nide1203,1.2,1.1,\n"
    plan = load_mission("m.csv", data, AGENTS, AREA)
    assert plan.paths[1] == (Waypoint(0.1, 0.2, 0.0), Waypoint(0.3, 0.2, 2.5))
    assert plan.paths[2] == (Waypoint(1.0, 1.0), Waypoint(1.2, 1.1))
    assert plan.timed and set(plan.paths) == {1, 2}
    semicolons = load_mission("m.csv", b"\xef\xbb\xbfagent;x;y\n3;0,5;1,25\n", AGENTS, AREA)
    assert semicolons.paths[3] == (Waypoint(0.5, 1.25),)


def test_json_and_excel_load_the_same_plan() -> None:
    document = {"agents": {"1": [[0.1, 0.2], [0.3, 0.4]], "ide1204": [[1, 1, 0], [1.5, 1, 3]]}}
    from_json = load_mission("m.json", json.dumps(document).encode(), AGENTS, AREA)
    book = xlsx(
        [
            ["Agent", "X", "Y", "T"],
            [1, 0.1, 0.2, None],
            [1, 0.3, 0.4, None],
            [None] * 4,
            ["ide1204", 1, 1, 0],
            ["ide1204", 1.5, 1, 3],
        ]
    )
    from_excel = load_mission("m.xlsx", book, AGENTS, AREA)
    assert from_json.paths == from_excel.paths
    assert from_excel.paths[3][1] == Waypoint(1.5, 1.0, 3.0)


@pytest.mark.parametrize(
    ("name", "data", "reason"),
    [
        ("m.csv", b"agent,x,y\n1,0.1,0.2\n9,0.1,0.2\n", "m.csv: row 3: unknown agent '9'"),
        ("m.csv", b"agent,x,y\n1,0.1,abc\n", "m.csv: row 2: y must be a number, not 'abc'"),
        ("m.csv", b"agent,x,y\n1,0.1,nan\n", "m.csv: row 2: y must be finite"),
        ("m.csv", b"agent,x,y\n1,0.1\n", "m.csv: row 2: y is missing"),
        ("m.csv", b"agent,x,y\n1,2.5,0.2\n", "m.csv: row 2: point (2.5, 0.2) is outside the arena"),
        ("m.csv", b"agent,x,y\n1,0.5,-0.1\n", "row 2: point (0.5, -0.1) is outside"),
        ("m.csv", b"agent,x,y,t\n1,0,0,1\n1,1,0,1\n", "m.csv: row 3: time 1 s does not increase"),
        (
            "m.csv",
            b"agent,x,y,t\n1,0,0,1\n1,1,0,\n",
            "row 3: agent 1 has times on some points only",
        ),
        ("m.csv", b"agent,x,y,t\n2,0,0,-1\n", "row 2: time -1 s is negative"),
        ("m.csv", b"agent,x,z\n1,0,0\n", "m.csv: row 1: unknown column 'z'"),
        ("m.csv", b"agent,x\n1,0\n", "m.csv: row 1: missing column(s) y"),
        ("m.csv", b"agent,x,y\n", "m.csv: no points"),
        ("m.csv", b"", "m.csv: empty"),
        ("m.csv", b"agent,x,y\n\xff,1,1\n", "m.csv: not UTF-8"),
        ("m.json", b"{", "m.json: not valid JSON"),
        ("m.json", b'{"agents": [1]}', 'expected {"agents"'),
        ("m.json", b'{"agents": {"1": [[0, 0], [1]]}}', "m.json: agent 1 point 2: expected [x, y]"),
        ("m.json", b'{"agents": {"2": [[0, true]]}}', "agent 2 point 1: y must be a number"),
        ("m.json", b'{"agents": {"1": [[0, 1e400]]}}', "agent 1 point 1: y must be finite"),
        ("m.xlsx", b"PK\x03\x04 not really", "m.xlsx: not an Excel .xlsx workbook"),
        ("m.txt", b"agent,x,y", "m.txt: unknown format '.txt'"),
    ],
)
def test_bad_files_name_the_file_row_and_reason(name: str, data: bytes, reason: str) -> None:
    with pytest.raises(MissionFileError) as caught:
        load_mission(name, data, AGENTS, AREA)
    assert reason in str(caught.value)


def test_bad_excel_rows_are_numbered_as_excel_shows_them() -> None:
    book = xlsx([["agent", "x", "y"], [1, 0.1, 0.1], [None, None, None], [2, "far", 0.3]])
    with pytest.raises(MissionFileError, match=r"m\.xlsx: row 4: x must be a number, not 'far'"):
        load_mission("m.xlsx", book, AGENTS, AREA)


def test_file_on_disk_and_no_area(tmp_path) -> None:
    path = tmp_path / "far.csv"
    path.write_bytes(b"agent,x,y\n1,40,-3\n")
    assert read_mission_file(path, AGENTS, None).paths[1] == (Waypoint(40.0, -3.0),)
    with pytest.raises(MissionFileError, match=r"missing\.csv: cannot be read"):
        read_mission_file(tmp_path / "missing.csv", AGENTS, None)
