"""The speed harmonization server as an infrastructure app in a scenario: the plug-in registers,
posts status and follows commands over the world's cellular model; bad app parameters fail the
scenario load naming the infrastructure node and the app."""

from __future__ import annotations

import pytest
import yaml

import carma.infrastructure.app as seam
from carma.core.errors import ConfigError
from carma.sim.scenario import SCENARIOS_DIR, load_scenario

APP_TARGET = "carma.infrastructure.speed_harmonization.app:speed_harmonization_app"


@pytest.fixture(autouse=True)
def registered_app(monkeypatch):
    """The seam's registry with the app, as the installed entry point gives it (a checkout run
    with PYTHONPATH reads older metadata)."""
    registry = seam.InfrastructureAppRegistry({**seam.BUILTIN_APPS, "speed_harmonization": APP_TARGET})
    monkeypatch.setattr(seam, "_registry", registry)


def _small(tmp_path, duration_s: float = 14.0, **app: object) -> str:
    data = yaml.safe_load((SCENARIOS_DIR / "speed-harmonization.yaml").read_text())
    data["duration_s"] = duration_s
    data["vehicles"] = [data["vehicles"][0]]  # veh0 at 1150 m: inside the server's control distance
    data["traffic"] = {}
    data["infrastructure"][0]["apps"][0].update(app)
    path = tmp_path / "sh.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_plugin_follows_the_server_over_the_simulated_cellular_link(tmp_path):
    from carma.session import Session

    session = Session(_small(tmp_path), seed=3)
    ctx = session.runner.build()
    server = ctx.nodes["/sh_server/speed_harmonization"]
    plugin = session.stacks["veh0"].nodes["guidance"].plugin_manager.handle("SpeedHarmonization").plugin
    seen = {}
    original = ctx.shutdown

    def read_then_shutdown():
        seen["server"] = server.report()
        seen["available"] = plugin.available
        seen["command"] = plugin.command
        original()

    ctx.shutdown = read_then_shutdown
    report = session.run()
    assert report["collisions"] == 0 and report["node_failures"] == []
    srv = seen["server"]
    # registration waits for the 3 s cellular set-up; then status and commands at 1 Hz
    assert srv["registered"] == 1 and srv["errors_total"] == 0
    assert 8 <= srv["requests"]["status"] <= 11 and srv["requests"]["commands"] == srv["requests"]["status"]
    assert seen["available"] and seen["command"].confidence == pytest.approx(0.8)
    assert report["radio"]["cellular_sent"] >= 2 * srv["requests_total"]  # every request answered


def test_bad_app_parameter_fails_the_load_naming_node_and_key(tmp_path):
    with pytest.raises(ConfigError, match=r"advisory_decel_mps2") as err:
        load_scenario(_small(tmp_path, advisory_decel_mps2=-1.0))
    assert "infrastructure[0].apps[0]" in str(err.value)
    with pytest.raises(ConfigError, match="no route file 'nowhere'"):
        from carma.session import Session

        Session(_small(tmp_path, route="nowhere"), seed=1).runner.build()
