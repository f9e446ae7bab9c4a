"""The one shape of a Socket.IO acknowledgement."""

from __future__ import annotations

import json

from arena.hub import acks


def test_an_ack_is_ok_with_its_fields_or_refused_with_the_reason() -> None:
    assert acks.ok() == {"ok": True}
    assert acks.ok(stopped=3, cameras=["top"]) == {"ok": True, "stopped": 3, "cameras": ["top"]}
    assert acks.refused("emergency stop in force") == {
        "ok": False,
        "error": "emergency stop in force",
    }
    assert json.loads(json.dumps(acks.refused("x"))) == {"ok": False, "error": "x"}
