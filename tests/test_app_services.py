"""Cleanup contexts say what they need; build_app checks it before anything starts."""

from __future__ import annotations

from collections.abc import AsyncIterator

import pytest
import socketio
from aiohttp import web

from arena.app.bus import BROADCAST_TOPICS, BUS_PUSH
from arena.app.game import GAME_SERVICE
from arena.app.keys import BUS, CONFIG, OPERATOR, PLAYERS, SEATS, SIO, STATE
from arena.app.namespaces import namespaces_service
from arena.app.relay import RELAY_SERVICE
from arena.app.robots import ROBOTS_SERVICE
from arena.app.services import MissingService, Service, checked_contexts
from arena.bus import Bus
from arena.hub.broadcaster import Broadcaster, StateNamespace
from arena.hub.emitter import Emitter


async def _nothing(app: web.Application) -> AsyncIterator[None]:
    yield


def _built() -> web.Application:
    """The keys build_app sets before the contexts (their values do not matter here)."""
    app = web.Application()
    for key in (CONFIG, BUS, SIO, SEATS, OPERATOR):
        app[key] = object()  # type: ignore[assignment]
    return app


def test_contexts_in_an_order_that_meets_every_need_are_kept_in_that_order() -> None:
    first = Service("first", _nothing, needs=(CONFIG,), provides=(RELAY_SERVICE.provides[0],))
    second = Service("second", _nothing, needs=RELAY_SERVICE.provides)
    assert checked_contexts(_built(), [first, second]) == [_nothing, _nothing]


def test_a_context_listed_before_what_it_needs_is_an_error_naming_both() -> None:
    services = [ROBOTS_SERVICE, GAME_SERVICE, RELAY_SERVICE]  # the relay comes too late
    with pytest.raises(MissingService, match=r"'game' needs .*relay.* before it"):
        checked_contexts(_built(), services)


def test_a_key_build_app_did_not_set_is_missing_too() -> None:
    app = web.Application()
    with pytest.raises(MissingService, match="'robots' needs config, bus, seats, operator,"):
        checked_contexts(app, [ROBOTS_SERVICE])


def test_namespaces_are_registered_only_after_every_owner_made_its_own() -> None:
    services = [namespaces_service(STATE, PLAYERS), BUS_PUSH]  # before the bus and without the game
    with pytest.raises(
        MissingService, match="'namespaces' needs state_namespace, players_namespace"
    ):
        checked_contexts(_built(), services)


async def test_the_namespaces_context_registers_each_namespace_it_names() -> None:
    app = _built()
    app[SIO] = socketio.AsyncServer(async_mode="aiohttp")
    app[STATE] = state = StateNamespace(Broadcaster(Bus(), Emitter(app[SIO])))
    context = namespaces_service(STATE).context(app)
    await anext(context)
    assert app[SIO].namespace_handlers == {"/state": state}


async def test_the_bus_context_leaves_no_broadcaster_on_the_bus_when_it_stops() -> None:
    app = _built()
    app[BUS] = bus = Bus()
    app[SIO] = socketio.AsyncServer(async_mode="aiohttp")
    context = BUS_PUSH.context(app)
    await anext(context)
    assert any(bus._subscribers.get(topic.name) for topic in BROADCAST_TOPICS)
    with pytest.raises(StopAsyncIteration):
        await anext(context)
    # A server stopped and built again in one process (the tests, `arena replay`) must not keep
    # handing every pose to the old broadcaster.
    assert not any(bus._subscribers.get(topic.name) for topic in BROADCAST_TOPICS)
