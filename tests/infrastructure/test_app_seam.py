"""The infrastructure seam: apps found through entry points, launched in their namespace
with radios bound to their node's id, frames exchanged over the world's channel model."""

from __future__ import annotations

import sys
import textwrap
from types import SimpleNamespace

import numpy as np
import pytest

from carma.infrastructure import app as seam
from carma.sim.errors import ScenarioError
from carma.sim.runner import ScenarioRunner
from carma.sim.scenario import parse_scenario

ECHO_APP = textwrap.dedent('''
    from dataclasses import dataclass, field
    import numpy as np
    from carma.core import Node
    from carma.msgs import carma_msgs, header
    from carma.infrastructure.app import comms_topics

    class EchoNode(Node):
        @dataclass(frozen=True)
        class Params:
            send_at_s: float = field(default=-1.0)
            peer: str = ""

        def on_configure(self):
            self.heard = []
            infra = self.namespace.strip("/")
            out, inbound = comms_topics(infra)
            self._out = self.create_publisher(carma_msgs.V2xFrame, out)
            self.create_subscription(carma_msgs.V2xFrame, inbound, self.heard.append)
            if self.params.send_at_s >= 0:
                self.create_timer(self.params.send_at_s, self._send)
            self.sent = 0

        def _send(self):
            if self.sent:
                return
            self.sent += 1
            self._out.publish(carma_msgs.V2xFrame(header=header(self.now()), psid=0x20, channel="dsrc",
                                                  payload=np.frombuffer(b"hello", dtype=np.uint8)))
            if self.params.peer:
                self._out.publish(carma_msgs.V2xFrame(header=header(self.now()), psid=0x21, channel="cellular",
                                                      peer_id=self.params.peer,
                                                      payload=np.frombuffer(b"direct", dtype=np.uint8)))

    NODES = {}

    def add_echo(ctx, spec, params):
        NODES[spec.id] = ctx.add_node(EchoNode, "echo", f"/{spec.id}", params)

    add_echo.Params = EchoNode.Params
''')


@pytest.fixture
def echo_registry(tmp_path, monkeypatch):
    (tmp_path / "echo_rsu_app.py").write_text(ECHO_APP)
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = SimpleNamespace(name="echo", value="echo_rsu_app:add_echo")
    registry = seam.InfrastructureAppRegistry(entry_points=[ep])
    monkeypatch.setattr(seam, "_registry", registry)
    yield registry
    sys.modules.pop("echo_rsu_app", None)


def _scenario(apps_a, apps_b=None):
    infra = [{"id": "rsu1", "downtrack_m": 300, "offset_m": 10, "apps": apps_a}]
    if apps_b is not None:
        infra.append({"id": "rsu2", "downtrack_m": 400, "offset_m": 10, "apps": apps_b})
    return parse_scenario({"name": "seam", "road": "arterial_signal", "duration_s": 6.0,
                           "infrastructure": infra}, "seam.yaml")


def test_entry_point_app_is_launched_in_its_namespace_and_exchanges_frames(echo_registry):
    scenario = _scenario([{"app": "echo"}], [{"app": "echo", "send_at_s": 1.0, "peer": "rsu1"}])
    runner = ScenarioRunner(scenario, seed=1)
    runner.run(6.0)  # the cellular link takes its setup delay (3 s) first
    mod = sys.modules["echo_rsu_app"]
    rsu1, rsu2 = mod.NODES["rsu1"], mod.NODES["rsu2"]
    assert rsu1.fqn == "/rsu1/echo" and rsu2.fqn == "/rsu2/echo"
    assert set(runner.infrastructure) == {"rsu1", "rsu2"}
    assert runner.infrastructure["rsu1"]["dsrc"].fqn == "/rsu1/drivers/dsrc"
    heard = {(f.channel, f.peer_id, bytes(np.asarray(f.payload, dtype=np.uint8))) for f in rsu1.heard}
    assert ("dsrc", "rsu2", b"hello") in heard
    assert ("cellular", "rsu2", b"direct") in heard
    assert not rsu2.heard  # nobody sent to it, and a radio does not hear itself


def test_unknown_app_fails_at_load_with_one_line_naming_node_and_app(echo_registry):
    with pytest.raises(ScenarioError) as err:
        _scenario([{"app": "no_such_app"}])
    text = str(err.value)
    assert "\n" not in text
    assert "rsu1" in text and "no_such_app" in text and "infrastructure[0].apps[0].app" in text


def test_broken_app_and_bad_params_fail_at_load(echo_registry, monkeypatch):
    broken = seam.InfrastructureAppRegistry(entry_points=[SimpleNamespace(name="broken", value="nowhere_mod:f")])
    monkeypatch.setattr(seam, "_registry", broken)
    with pytest.raises(ScenarioError, match="infrastructure 'rsu1'.*broken.*failed to load"):
        _scenario([{"app": "broken"}])
    monkeypatch.setattr(seam, "_registry", echo_registry)
    with pytest.raises(ScenarioError, match="infrastructure\\[0\\].apps\\[0\\]"):
        _scenario([{"app": "echo", "no_such_key": 1}])


def test_old_scenarios_load_without_apps_and_start_no_radios():
    scenario = parse_scenario({"name": "plain", "road": "arterial_signal",
                               "infrastructure": [{"id": "rsu1", "downtrack_m": 600}]}, "plain.yaml")
    assert scenario.infrastructure[0].apps == []
    runner = ScenarioRunner(scenario, seed=1)
    runner.build()
    try:
        assert runner.infrastructure == {}
        assert not [n for n in runner.ctx.nodes if n.startswith("/rsu1/")]
    finally:
        runner.ctx.shutdown()


def test_builtin_signal_controller_is_registered():
    assert "signal_controller" in seam.InfrastructureAppRegistry(entry_points=()).names()
    factory = seam.load_app("signal_controller")
    assert callable(factory) and hasattr(factory, "Params")
