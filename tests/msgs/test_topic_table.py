"""The platform topic table names every topic once, with a real message type, and the
nodes and metrics use those names."""

from __future__ import annotations

import pytest

from carma import msgs
from carma.msgs import topics


def test_every_entry_has_a_known_type_and_a_unique_name():
    names = [t.name for t in topics.VEHICLE_TOPICS + topics.WORLD_TOPICS]
    assert len(names) == len(set(names))
    for spec in topics.VEHICLE_TOPICS + topics.WORLD_TOPICS:
        assert msgs.typename_of(spec.msg_type) == spec.type_name
        assert spec.rate_hz >= 0.0
        assert not spec.name.endswith("/")


def test_names_under_a_vehicle_and_world_topics_stay_absolute():
    assert topics.HOST_STATE.under("/veh1") == "/veh1/environment/host_state"
    assert topics.HOST_STATE.under("veh1") == "/veh1/environment/host_state"
    assert topics.SIM_EVENTS.under("/veh1") == "/sim/events"
    assert topics.by_name("guidance/state") is topics.GUIDANCE_STATE
    with pytest.raises(KeyError, match="not in the platform topic table"):
        topics.by_name("guidance/nope")


def test_a_running_stack_uses_the_table():
    """Every topic the 'cruise' stack of veh1 creates is in the table, with the table's type."""
    from carma.session import Session

    ctx = Session("cruise", seed=1).runner.build()
    try:
        known = {t.under("/veh1"): t for t in topics.VEHICLE_TOPICS}
        used = {name: e for name, e in ctx.graph.topics.items() if name.startswith("/veh1/")}
        assert used, "the stack created no topics"
        assert sorted(n for n in used if n not in known) == []
        assert {n: e.type for n, e in used.items() if e.type != known[n].type_name} == {}
    finally:
        ctx.shutdown()
