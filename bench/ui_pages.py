"""What the browser pages cost the platform: a paced scenario with N pages open.

Runs SCENARIO on the simulated clock paced to real time with the UI (as ``carma sim run
SCENARIO --ui`` does), opens one operator page and N-1 observer pages in headless Chromium
(Debian's /usr/bin/chromium, or $CARMA_CHROMIUM) for HOLD seconds, and prints the messages
each page received, the bridge's figures (sent, dropped, shed) and the run's CPU time (this
process only; the browser is another process).  Run it with 0 pages for the baseline.

    PYTHONPATH=src python bench/ui_pages.py --pages 4          # 1 operator + 3 observers
    PYTHONPATH=src python bench/ui_pages.py --pages 0          # the same run without pages
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="cruise")
    parser.add_argument("--pages", type=int, default=4, help="pages to open (the first is the operator page)")
    parser.add_argument("--duration", type=float, default=40.0, help="simulated seconds (paced to real time)")
    parser.add_argument("--hold", type=float, default=25.0, help="seconds the pages stay open")
    args = parser.parse_args()

    from carma.cli._ui import scene_provider
    from carma.session import Session
    from carma.ui.pacing import Pacer
    from carma.ui.service import UiService

    session = Session(args.scenario, seed=1)
    ui = UiService(port=0, token="bench-token-0123456789", announce=None, scene=scene_provider(session.scenario))
    session.runner.metrics.append(ui)
    session.runner.metrics.append(Pacer(1.0))
    reports: list = []
    cpu0 = time.process_time()
    runner = threading.Thread(target=lambda: reports.append(session.run(args.duration)))
    runner.start()
    if not ui.ready.wait(60):
        raise SystemExit("the UI did not start")
    received: list[int] = []
    if args.pages > 0:
        from playwright.sync_api import sync_playwright

        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=os.environ.get("CARMA_CHROMIUM", "/usr/bin/chromium"),
                                        headless=True, args=["--no-sandbox"])
            pages = []
            for k in range(args.pages):
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.goto(ui.page_url("observer" if k else ""))
                pages.append(page)
            time.sleep(args.hold)
            received = [page.evaluate("window.carma.ros.received") for page in pages]
            browser.close()
    runner.join()
    cpu_s = time.process_time() - cpu0
    metrics = reports[0]["metrics"]
    out = {"scenario": args.scenario, "pages": args.pages, "hold_s": args.hold, "cpu_s": round(cpu_s, 2),
           "messages_per_page_per_s": [round(n / args.hold, 1) for n in received],
           "ui": {k: metrics["ui"].get(k) for k in ("messages_sent", "dropped", "shed", "clients_total")},
           "pacing": metrics["pacing"]}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
