"""The platoon never relies on V2X for collision avoidance (issue 11): the messages stop at
the moment the leader brakes hard, with the platoon at its 0.6 s time gap.

The leader's safety driver brakes at 6 m/s^2 to a stop (a brake tap held 10 s, which also
takes the leader out of automation), and from the same instant every DSRC frame is lost:
no STATUS, no BSM, no departure announcement.  The followers' cooperative envelope ends
0.3 s later with their data (docs/SAFETY.md); the forward-collision guard, on radar alone,
has to stop the string.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from carma.session import run_session
from carma.sim.scenario import SCENARIOS_DIR

BRAKE_AT_S = 22.0


def _scenario(tmp_path: Path, vehicles: int = 4) -> Path:
    data = yaml.safe_load((SCENARIOS_DIR / "platoon_disturbance.yaml").read_text())
    lead, template = data["vehicles"][0], data["vehicles"][1]
    lead = dict(lead, driver={"idm": {"time_headway_s": 0.6}, "brake_tap_decel_mps2": 6.0,
                              "brake_tap_duration_s": 10.0})
    data["vehicles"] = [lead] + [dict(template, id=f"veh{k}", downtrack_m=lead["downtrack_m"] - 22.0 * k)
                                 for k in range(1, vehicles)]
    data["events"] = [
        {"type": "brake_tap", "vehicle": "veh0", "at_s": BRAKE_AT_S},
        {"type": "radio_degradation", "at_s": BRAKE_AT_S, "duration_s": 100.0, "extra_loss": 1.0,
         "channel": "dsrc"},
    ]
    data["name"] = "platoon_messages_stop"
    path = tmp_path / "platoon_messages_stop.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Path:
    return _scenario(tmp_path_factory.mktemp("platoon_guard"))


@pytest.fixture(scope="module")
def report(scenario):
    return run_session(str(scenario), seed=1, duration_s=BRAKE_AT_S + 10.0)


def test_the_platoon_had_formed_at_its_cooperative_gap(report) -> None:
    platoons = report.get("platoons") or []
    assert platoons and max(p.get("max_size", 0) for p in platoons) == 4
    main = max(platoons, key=lambda p: p.get("max_size", 0))
    assert main["time_gap_mean_s"] == pytest.approx(0.68, abs=0.05)


def test_messages_stopping_while_the_leader_brakes_hard_end_without_a_collision(report) -> None:
    assert report["collisions"] == 0
    vehicles = report["vehicles"]
    assert [d["reason"] for d in vehicles["veh0"]["disengagements"]] == ["driver override"]
    # every follower's guard acted on radar alone; the first one up to an emergency stop
    for k in (1, 2, 3):
        levels = vehicles[f"veh{k}"]["safety_interventions"]
        assert "BRAKE" in levels, f"veh{k}: {levels}"
    assert "EMERGENCY_STOP" in vehicles["veh1"]["safety_interventions"]
    assert vehicles["veh1"]["max_decel_mps2"] > 6.0


def test_without_the_guard_the_same_platoon_collides(scenario) -> None:
    # what the guard is there for: the CACC's fallback (ACC at comfort braking) is not enough
    off = tuple(f"veh{k}.guidance.guard_enabled=false" for k in (1, 2, 3))
    report = run_session(str(scenario), seed=1, overrides=off, duration_s=BRAKE_AT_S + 10.0)
    assert report["collisions"] >= 1
