"""The operator page on a two-vehicle run (the lane-change scenario, paced to twice real
time): the vehicle picker lists both CARMA vehicles, the fake steering driver's lane change
prompt is shown as it comes, an instruction that needs acknowledging gets an Acknowledge
button, and the operator's speed limit is published and heard back."""

from __future__ import annotations

import os
import shutil
import threading

import pytest

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the test extra (pip install -e '.[test]')")

from carma.cli._ui import scene_provider  # noqa: E402
from carma.guidance.plugins.services import InstructionType  # noqa: E402
from carma.session import Session  # noqa: E402
from carma.ui.pacing import Pacer  # noqa: E402
from carma.ui.service import UiService  # noqa: E402

CHROMIUM = next((c for c in (os.environ.get("CARMA_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"))
                 if c and os.path.isfile(c) and os.access(c, os.X_OK)), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary found (apt-get install chromium; "
                                                         "CARMA_CHROMIUM=PATH names another)")
TOKEN = "prompt-test-token-0123456789"


@pytest.fixture(scope="module")
def lane_change_run():
    session = Session("lane-change", seed=1)
    ui = UiService(port=0, token=TOKEN, announce=None, scene=scene_provider(session.scenario))
    session.runner.metrics.append(ui)
    session.runner.metrics.append(Pacer(2.0))
    runner = threading.Thread(target=lambda: session.run(60.0), daemon=True)
    runner.start()
    assert ui.ready.wait(30.0), "the session did not start the UI"
    ui.session = session  # the test asks veh1's guidance for an instruction on the executor thread
    yield ui
    session.stop()
    runner.join(20.0)


def test_vehicle_picker_lane_change_prompt_and_acknowledge(lane_change_run, tmp_path):
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 1000})
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(lane_change_run.page_url() + "#vehicle=veh1")
        page.wait_for_function("window.carma && window.carma.vehicles.length === 2", timeout=15000)
        assert [o.get_attribute("value") for o in page.query_selector_all("#vehicle-picker option")] == ["veh1", "veh2"]
        assert page.evaluate("window.carma.vehicle") == "veh1"

        # the fake steering driver asks the driver of veh1 to change lanes (about 9 s simulated)
        page.wait_for_function("window.carma.view.prompt === 'change lane left'", timeout=20000)
        assert page.is_visible("#prompt") and "change lane left" in page.inner_text("#prompt")
        assert "change lane left" in page.inner_text("#instructions")
        page.screenshot(path=str(tmp_path / "prompt.png"))

        # an instruction that needs acknowledging (guidance's own, with its id and response
        # service) gets a button; the acknowledgement goes to guidance, which accepts it once
        page.fill("#token", TOKEN)
        page.click("#auth-btn")
        page.wait_for_function("document.querySelector('#role').textContent === 'operator'", timeout=5000)
        session = lane_change_run.session
        guidance = session.runner.stacks["veh1"].nodes["guidance"]
        session.runner.ctx.executor.call_soon_threadsafe(guidance.instruct, "confirm the test instruction",
                                                         InstructionType.ACK_REQUIRED)
        page.wait_for_selector("button.ack:not([disabled])", timeout=5000)
        page.click("button.ack")
        page.wait_for_function("window.carma.instructions.some(i => i.msg === 'confirm the test instruction' && i.acked)",
                               timeout=5000)
        assert "acknowledged" in page.inner_text("#instructions")
        assert guidance.instructions.acknowledged == 1 and not guidance.instructions.pending

        # switching vehicles resubscribes: veh2's own speed and guidance state
        page.select_option("#vehicle-picker", "veh2")
        page.wait_for_function("window.carma.vehicle === 'veh2' && window.carma.view.speed_mps > 0", timeout=5000)
        assert "vehicle=veh2" in page.url

        # the operator's speed limit for veh2: published by the page, heard back on the topic
        page.fill("#speed-limit-input", "18.5")
        page.click("#speed-limit-set")
        page.wait_for_function("window.carma.view.operator_limit_mps === 18.5", timeout=5000)
        assert "18.5 m/s" in page.inner_text("#operator-limit")
        page.click("#speed-limit-clear")
        page.wait_for_function("window.carma.view.operator_limit_mps === null", timeout=5000)
        browser.close()
    assert errors == []
