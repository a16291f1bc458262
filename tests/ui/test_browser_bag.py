"""``carma bag play FILE --ui``: the observer page over a recording, in headless Chromium.

A short cruise run is recorded (simulated clock), played back as a separate process with
``--ui`` (the addresses read from what it prints), and the observer page draws the
recording's world state on the road of the scenario the recording names."""

from __future__ import annotations

import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time

import pytest

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the test extra (pip install -e '.[test]')")

from carma.session import Session  # noqa: E402

CHROMIUM = next((c for c in (os.environ.get("CARMA_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"))
                 if c and os.path.isfile(c) and os.access(c, os.X_OK)), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary found (apt-get install chromium; "
                                                         "CARMA_CHROMIUM=PATH names another)")

PAGES = re.compile(r"^ui: operator page (http://127\.0\.0\.1:\d+/)#token=\S+  observer page (\S+)$")


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("bag_ui") / "cruise.mcap"
    Session("cruise", seed=1, record=str(path)).run(8.0)
    return str(path)


def test_bag_play_ui_serves_the_observer_page_over_the_recording(recording, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "carma", "bag", "play", recording, "--ui", "--ui-port", "0",
                             "--ui-hold", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line.rstrip("\n")) for line in proc.stdout], daemon=True).start()
    try:
        deadline, observer = time.monotonic() + 30.0, None
        while observer is None and time.monotonic() < deadline and proc.poll() is None:
            try:
                match = PAGES.match(lines.get(timeout=0.2))
            except queue.Empty:
                continue
            if match:
                observer = match.group(2)
        assert observer, f"no page line; stderr: {proc.stderr.read()[-2000:] if proc.poll() is not None else ''}"
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(observer)
            page.wait_for_function("window.carma && window.carma.birdseye.vehiclesDrawn >= 2", timeout=15000)
            page.wait_for_function("window.carma.birdseye.scene && window.carma.birdseye.scene.road === 'freeway_speed_zones'",
                                   timeout=5000)
            assert "(recording)" in page.inner_text("#page-title")
            assert page.query_selector(".command") is None
            page.wait_for_function("window.carma.view.speed_mps > 15", timeout=10000)  # veh1's recorded host state
            page.screenshot(path=str(tmp_path / "ui_observer_recording.png"))
            browser.close()
        assert errors == []
    finally:
        proc.terminate()
        proc.wait(timeout=20)
