"""What the pages stand on, without a browser: the packaged pages and generated documents
served beside the bridge, the scene of a road, and the pacer of simulated-clock runs."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import pytest

pytest.importorskip("websockets", reason="websockets is a dependency of carma.ui")

from carma.cli._ui import recording_scene, scene_provider  # noqa: E402
from carma.core import Context  # noqa: E402
from carma.core.errors import ConfigError  # noqa: E402
from carma.sim.scenario import load_scenario  # noqa: E402
from carma.ui.pacing import Pacer  # noqa: E402
from carma.ui.scene import RsuSpec, scene_document  # noqa: E402
from carma.ui.service import WEB_DIR, UiService  # noqa: E402


def get(url: str) -> tuple[int, bytes, str]:
    try:
        with urllib.request.urlopen(url, timeout=5) as response:
            return response.status, response.read(), response.headers.get("Content-Type", "")
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read(), exc.headers.get("Content-Type", "")


def test_the_pages_and_documents_are_served_beside_the_bridge():
    ctx = Context.realtime(seed=1)
    ui = UiService(port=0, token="t" * 16, announce=None, scene=lambda: b'{"road": "r"}',
                   config=lambda: {"source": "simulation", "scenario": "cruise"})
    try:
        ui.attach(ctx)
        base = ui.page_url()
        status, body, ctype = get(base)
        assert status == 200 and ctype == "text/html" and b"js/operator.js" in body
        status, body, _ = get(base + "observer")  # no extension: observer.html
        assert status == 200 and b"js/observer.js" in body and b"operator.js" not in body
        status, _, ctype = get(base + "js/rosbridge.js")
        assert status == 200 and ctype == "text/javascript"  # ES modules need a JavaScript type
        status, body, ctype = get(base + "config.json")
        config = json.loads(body)
        assert ctype == "application/json" and config["clock"] == "wall" and config["scene"] is True
        assert config["scenario"] == "cruise"
        assert json.loads(get(base + "scene.json")[1]) == {"road": "r"}
        assert get(base + "nothing-here")[0] == 404
    finally:
        ui.stop()
        ctx.shutdown()


def test_every_file_a_page_loads_is_packaged():
    import re

    for page in ("index.html", "observer.html"):
        text = (WEB_DIR / page).read_text()
        for ref in re.findall(r'(?:src|href)="((?:js|css)/[^"]+)"', text):
            assert (WEB_DIR / ref).is_file(), f"{page} loads {ref}"
    for module in WEB_DIR.glob("js/*.js"):
        for ref in re.findall(r'from "\./([^"]+)"', module.read_text()):
            assert (WEB_DIR / "js" / ref).is_file(), f"{module.name} imports {ref}"
    # the observer page never loads the command controls
    assert "operator.js" not in (WEB_DIR / "observer.html").read_text()
    assert "./operator.js" not in (WEB_DIR / "js" / "observer.js").read_text()


def test_scene_of_a_signalised_road_with_its_rsu():
    scenario = load_scenario("traffic-signal")
    doc = json.loads(scene_provider(scenario)())
    road = scenario.road
    assert doc["road"] == road.name and len(doc["lanes"]) == road.lane_count
    lane = doc["lanes"][0]
    assert len(lane["left"]) == len(lane["right"]) == len(lane["centre"]) >= 2
    assert doc["signals"] and all(len(s["stop_line"]) == 2 for s in doc["signals"])
    assert [r["id"] for r in doc["rsus"]] == [n.id for n in scenario.infrastructure]
    assert doc["rsus"][0]["apps"] == ["signal_controller"]
    # the lane edges are one lane width apart (about; sampled points are exact)
    from carma.environment.geometry import LocalFrame, GeoPoint

    frame = LocalFrame(GeoPoint(*lane["right"][0], 0.0))
    e0, n0, _ = frame.to_enu(*lane["right"][1], 0.0)
    e1, n1, _ = frame.to_enu(*lane["left"][1], 0.0)
    assert abs(((e1 - e0) ** 2 + (n1 - n0) ** 2) ** 0.5 - road.lane_width_m) < 0.05


def test_a_long_road_is_sampled_coarsely_and_a_bad_one_refused():
    scenario = load_scenario("platoon")
    doc = scene_document(scenario.road, [RsuSpec("rsu9", 100.0, 10.0)])
    assert all(len(lane["centre"]) <= 600 for lane in doc["lanes"])
    assert doc["rsus"][0]["id"] == "rsu9"

    class NoRoad:
        name, length_m, lane_width_m, lanes = "empty", 0.0, 3.7, ()

    with pytest.raises(ValueError, match="road 'empty' has no length"):
        scene_document(NoRoad())


def test_a_recording_names_its_scenario_or_says_why_not():
    scene, name = recording_scene({"carma": {"scenario": "cruise", "scenario_source": ""}})
    assert name == "cruise" and json.loads(scene())["road"] == "freeway_speed_zones"
    scene, reason = recording_scene({"carma": {"scenario": "no-such-scenario"}})
    assert scene is None and "names no scenario" in reason


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def monotonic(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


def test_the_pacer_holds_simulated_time_to_the_wall_clock():
    wall = FakeClock()
    ctx = Context.simulated(seed=1)
    pacer = Pacer(2.0, period_s=0.1, monotonic=wall.monotonic, sleep=wall.sleep)
    pacer.attach(ctx)
    ctx.spin_for(10.0)
    figures = pacer.finish()
    assert abs((wall.t - 100.0) - 5.0) < 0.06  # 10 s simulated at 2x: 5 s of wall time
    assert figures["speed"] == 2.0 and abs(figures["achieved_speed"] - 2.0) < 0.05
    assert figures["worst_behind_s"] == 0.0
    ctx.spin_for(1.0)
    assert abs((wall.t - 100.0) - 5.0) < 0.06  # finished: no more pacing
    ctx.shutdown()


def test_a_slow_run_is_not_slowed_further_and_bad_options_are_one_line():
    wall = FakeClock()
    ctx = Context.simulated(seed=1)
    pacer = Pacer(1.0, period_s=0.1, monotonic=wall.monotonic, sleep=wall.sleep)
    pacer.attach(ctx)
    ctx.executor.call_later(0.5, lambda: setattr(wall, "t", wall.t + 3.0))  # a 3 s stall
    ctx.spin_for(2.0)
    assert pacer.worst_behind_s > 2.0 and pacer.figures()["achieved_speed"] < 1.0
    ctx.shutdown()
    with pytest.raises(ConfigError, match="ui speed: must be a positive number"):
        Pacer(0.0)
    with pytest.raises(ConfigError, match="the run follows the wall clock already"):
        realtime = Context.realtime(seed=1)
        try:
            Pacer(1.0).attach(realtime)
        finally:
            realtime.shutdown()
