"""The operator and observer pages in headless Chromium (Debian's ``chromium``, driven by
Playwright; never a downloaded browser), on the cruise scenario paced to real time as
``carma sim run NAME --ui`` runs it.

The operator page: authenticate with the token, select a route and start it, activate a
plug-in, engage, and see the displayed speed rise.  The observer page: no command control
in the DOM, and the bird's-eye canvas draws the vehicles of ``/sim/world_state``.

Screenshots go to the test's tmp_path; ``CARMA_UI_SCREENSHOTS=docs/figures`` also writes
``ui_operator.png`` and ``ui_observer.png`` there (how docs/figures is made, see docs/UI.md).
"""

from __future__ import annotations

import os
import shutil
import threading
from pathlib import Path

import pytest
import yaml

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the test extra (pip install -e '.[test]')")

from carma.cli._ui import scene_provider  # noqa: E402
from carma.session import Session  # noqa: E402
from carma.ui.pacing import Pacer  # noqa: E402
from carma.ui.service import UiService  # noqa: E402

TOKEN = "browser-test-token-0123456789"
ROUTE = "freeway_speed_zones"


def chromium_binary() -> str | None:
    """Debian's chromium (CI installs it: .ci/run); CARMA_CHROMIUM names another binary."""
    for candidate in (os.environ.get("CARMA_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"),
                      shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


CHROMIUM = chromium_binary()
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary found (apt-get install chromium; "
                                                         "CARMA_CHROMIUM=PATH names another)")


def screenshot(page, tmp_path: Path, name: str) -> Path:
    """The page as a PNG in tmp_path, and in $CARMA_UI_SCREENSHOTS when it is set."""
    path = tmp_path / name
    page.screenshot(path=str(path), full_page=False)
    wanted = os.environ.get("CARMA_UI_SCREENSHOTS")
    if wanted:
        Path(wanted).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, Path(wanted) / name)
    return path


@pytest.fixture(scope="module")
def operator_scenario(tmp_path_factory) -> str:
    """Cruise where the operator does everything from the page: the route is loaded but not
    started (``route.auto_start: false``), the simulated operator never presses engage and the
    simulated driver holds 20 m/s (below the 29 m/s limit), so the speed rises only once the
    page has started the route and engaged guidance."""
    from importlib import resources

    scenario = yaml.safe_load(resources.files("carma.data").joinpath("scenarios/cruise.yaml").read_text())
    (veh1,) = [v for v in scenario["vehicles"] if v["id"] == "veh1"]
    veh1["driver"] = {"desired_speed_mps": 20.0}
    veh1["config"]["operator"] = {"engage_at_s": None}
    veh1["config"]["route"] = {"auto_start": False}
    path = tmp_path_factory.mktemp("browser") / "cruise_browser.yaml"
    path.write_text(yaml.safe_dump(scenario))
    return str(path)


@pytest.fixture(scope="module")
def paced_run(operator_scenario):
    """The scenario on the simulated clock paced to real time, with the pages (what
    ``carma sim run FILE --ui`` does); stopped at the end of the module."""
    session = Session(operator_scenario, seed=1)
    ui = UiService(port=0, token=TOKEN, announce=None, scene=scene_provider(session.scenario),
                   config={"source": "simulation", "scenario": "cruise (browser test)", "pacing": "1x real time"})
    session.runner.metrics.append(ui)
    session.runner.metrics.append(Pacer(1.0))
    reports: list = []
    runner = threading.Thread(target=lambda: reports.append(session.run(120.0)), daemon=True)
    runner.start()
    assert ui.ready.wait(30.0), "the session did not start the UI"
    yield ui
    session.stop()
    runner.join(20.0)
    assert reports, "the session did not end"
    pacing = reports[0]["metrics"]["pacing"]
    assert pacing["speed"] == 1.0 and pacing["ticks"] > 100  # paced every 50 ms of simulated time


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        yield browser
        browser.close()


def open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1280, "height": 1100})
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(url)
    return page, errors


def view(page, key: str):
    return page.evaluate(f"window.carma && window.carma.view[{key!r}]")


def test_operator_page_selects_a_route_activates_a_plugin_engages_and_the_speed_rises(paced_run, browser, tmp_path):
    page, errors = open_page(browser, paced_run.page_url())
    try:
        page.wait_for_function("window.carma && window.carma.view.guidance_state", timeout=15000)
        # without the token every command control is disabled and says why
        assert page.is_disabled("#engage") and page.is_disabled("#route-select-btn")
        assert "operator token" in page.inner_text(".command-note")
        assert page.inner_text("#role") == "observer"

        page.fill("#token", TOKEN)
        page.click("#auth-btn")
        page.wait_for_function("document.querySelector('#role').textContent === 'operator'", timeout=5000)
        assert page.is_enabled("#route-select-btn")

        page.wait_for_function(f"[...document.querySelectorAll('#route-select option')].some(o => o.value === {ROUTE!r})",
                               timeout=5000)
        page.select_option("#route-select", ROUTE)
        page.click("#route-select-btn")
        page.wait_for_function("window.carma.view.route_state === 'WAITING_TO_START'", timeout=5000)
        page.wait_for_selector("#route-start:not([disabled])", timeout=5000)  # once the host is on the route
        page.click("#route-start")
        try:
            page.wait_for_function("window.carma.view.route_state === 'FOLLOWING_ROUTE'", timeout=5000)
        except sync_api.TimeoutError:
            raise AssertionError(f"the route did not start: {page.inner_text('#command-result')}") from None

        page.wait_for_selector("input.plugin-toggle[data-plugin='Platooning']:not([disabled])", timeout=5000)
        assert view(page, "plugins")["Platooning"] is False
        page.click("tr[data-plugin='Platooning'] .switch")
        page.wait_for_function("window.carma.view.plugins.Platooning === true", timeout=5000)

        page.wait_for_selector("#engage:not([disabled])", timeout=10000)
        speed_before = float(page.inner_text("#speed"))
        assert speed_before < 21.0  # the simulated driver holds about 20 m/s
        page.click("#engage")
        page.wait_for_function("window.carma.view.guidance_state === 'ENGAGED'", timeout=5000)
        page.wait_for_function(f"parseFloat(document.querySelector('#speed').textContent) > {speed_before + 1.5}",
                               timeout=12000)
        assert page.inner_text("#engage") == "Disengage guidance"
        assert view(page, "lon_plugin").startswith("Cruising")
        assert float(page.inner_text("#limit")) > 25.0  # 65 mph zone
        page.wait_for_timeout(600)  # one more plan-view frame and driver status for the picture
        assert screenshot(page, tmp_path, "ui_operator.png").stat().st_size > 10_000
        assert errors == []
    finally:
        page.close()


def test_observer_page_has_no_command_controls_and_draws_every_vehicle(paced_run, browser, tmp_path):
    page, errors = open_page(browser, paced_run.page_url("observer"))
    try:
        for selector in (".command", "#engage", "#auth-form", "#token", ".plugin-toggle", "#route-select", "button.ack"):
            assert page.query_selector(selector) is None, selector
        page.wait_for_function("window.carma && window.carma.birdseye && window.carma.birdseye.vehiclesDrawn >= 2",
                               timeout=15000)
        page.wait_for_function("window.carma.birdseye.scene && window.carma.birdseye.scene.lanes.length === 2",
                               timeout=5000)
        first = page.evaluate("window.carma.worldMessages")
        page.wait_for_timeout(1000)
        rate_hz = page.evaluate("window.carma.worldMessages") - first
        assert rate_hz >= 5  # /sim/world_state at 10 Hz
        drawn = page.evaluate("window.carma.birdseye.vehiclesDrawn")
        total = page.evaluate("window.carma.birdseye.world.vehicles.length")
        assert drawn == total  # the whole road fits: every vehicle is drawn
        page.wait_for_function("window.carma.view.speed_mps > 0", timeout=5000)  # the read-only driver view too
        # follow veh1 (zooms in on it), then the wheel zooms out around the cursor
        scale = page.evaluate("window.carma.birdseye.view.scale")
        page.check("#follow")
        page.wait_for_function(f"window.carma.birdseye.view.scale > {scale * 2}", timeout=3000)
        scale = page.evaluate("window.carma.birdseye.view.scale")
        box = page.query_selector("#world-canvas").bounding_box()
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        page.mouse.wheel(0, 300)
        page.wait_for_function(f"window.carma.birdseye.view.scale < {scale / 1.2}", timeout=3000)
        assert page.evaluate("window.carma.birdseye.follow") == "veh1"
        page.wait_for_timeout(500)
        assert screenshot(page, tmp_path, "ui_observer.png").stat().st_size > 10_000
        # a drag pans the view and stops following
        cx = page.evaluate("window.carma.birdseye.view.cx")
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] / 2 - 150, box["y"] + box["height"] / 2, steps=5)
        page.mouse.up()
        assert page.evaluate("window.carma.birdseye.follow") is None
        moved_m = page.evaluate("window.carma.birdseye.view.cx") - cx
        assert moved_m > 100 / page.evaluate("window.carma.birdseye.view.scale")
        assert errors == []
    finally:
        page.close()
