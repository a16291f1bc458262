"""An HTML page with a run's figures and its JSON metrics (``carma report``).

One self-contained directory: ``index.html``, the PNGs of :mod:`carma.report.plots` next to
it, and ``report.json`` when a session report is given (``carma sim run --plots``).  The
page shows the headline numbers per vehicle and per platoon, the figures, and the whole
JSON report in a collapsible block, escaped.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

from carma.bag.reader import BagReader
from carma.report.plots import write_figures

__all__ = ["render_page", "write_report_page"]

_VEHICLE_KEYS = (("distance_m", "distance [m]", ".1f"), ("mean_speed_mps", "mean speed [m/s]", ".2f"),
                 ("guidance_engaged_s", "engaged [s]", ".1f"), ("speed_tracking_rms_mps", "speed rms [m/s]", ".2f"),
                 ("max_accel_mps2", "max accel [m/s²]", ".2f"), ("max_decel_mps2", "max decel [m/s²]", ".2f"),
                 ("min_time_to_collision_s", "min TTC [s]", ".1f"))


def _fmt(value: Any, spec: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, (int, float)):
        return format(value, spec)
    return html.escape(str(value))


def _vehicle_table(report: dict) -> str:
    vehicles = report.get("vehicles") or {}
    if not vehicles:
        return ""
    head = "".join(f"<th>{html.escape(label)}</th>" for _k, label, _s in _VEHICLE_KEYS)
    rows = []
    for vid, v in sorted(vehicles.items()):
        cells = "".join(f"<td>{_fmt(v.get(k), spec)}</td>" for k, _label, spec in _VEHICLE_KEYS)
        rows.append(f"<tr><th>{html.escape(vid)}</th>{cells}</tr>")
    return f"<h2>Vehicles</h2><table><tr><th>vehicle</th>{head}</tr>{''.join(rows)}</table>"


def _platoon_table(report: dict) -> str:
    platoons = report.get("platoons") or []
    if not platoons:
        return ""
    rows = []
    for p in platoons:
        peaks = ", ".join(_fmt(x, ".2f") for x in (p.get("max_spacing_error_m") or []))
        rows.append(f"<tr><td>{html.escape(str(p.get('platoon_id', ''))[:8])}</td><td>{p.get('max_size', '')}</td>"
                    f"<td>{_fmt(p.get('time_gap_mean_s'), '.2f')}</td><td>{_fmt(p.get('gap_error_rms_m'), '.2f')}</td>"
                    f"<td>{peaks or '–'}</td><td>{html.escape(str(p.get('string_stable')))}</td></tr>")
    return ("<h2>Platoons</h2><table><tr><th>platoon</th><th>max size</th><th>time gap [s]</th>"
            "<th>gap error rms [m]</th><th>peak spacing error per follower [m]</th><th>string stable</th></tr>"
            + "".join(rows) + "</table>")


def render_page(figures: dict[str, Path], report: dict | None, info: dict, title: str) -> str:
    """The page's HTML text (figures linked by file name, relative to the page)."""
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             "<style>body{font-family:sans-serif;margin:2em;max-width:1100px}"
             "table{border-collapse:collapse;margin-bottom:1em}td,th{border:1px solid #ccc;padding:3px 8px;"
             "text-align:right}img{max-width:100%;border:1px solid #eee;margin:0.5em 0}"
             "pre{background:#f6f6f6;padding:1em;overflow:auto;max-height:40em}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    summary = (f"recording {html.escape(info.get('path', ''))}: {info.get('messages', 0)} messages on "
               f"{len(info.get('topics', []))} topics, {info.get('duration_s', 0.0):.1f} s")
    if report:
        summary = (f"scenario {html.escape(str(report.get('scenario')))} (seed {report.get('seed')}): "
                   f"{report.get('sim_time_s', 0.0):.1f} s simulated, collisions {report.get('collisions', 0)}"
                   f"{' (INTERRUPTED)' if report.get('interrupted') else ''}; ") + summary
    parts.append(f"<p>{summary}</p>")
    if report:
        parts.append(_vehicle_table(report))
        parts.append(_platoon_table(report))
    parts.append("<h2>Figures</h2>")
    for name, path in figures.items():
        parts.append(f"<figure><img src='{html.escape(path.name)}' alt='{html.escape(name)}'>"
                     f"<figcaption>{html.escape(name)}</figcaption></figure>")
    if report:
        parts.append("<h2>Metrics (JSON)</h2><details><summary>report.json</summary><pre>"
                     + html.escape(json.dumps(report, indent=2, default=str)) + "</pre></details>")
    parts.append("</body></html>")
    return "\n".join(p for p in parts if p)


def write_report_page(bag: str | Path | BagReader, out_dir: str | Path, *, report: dict | None = None,
                      title: str = "") -> Path:
    """Figures, ``report.json`` (when given) and ``index.html`` in ``out_dir``; returns the page."""
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = write_figures(reader, out)
    info = reader.info().to_dict()
    if report is not None:
        (out / "report.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    scenario = (report or {}).get("scenario") or info.get("metadata", {}).get("carma", {}).get("scenario", "")
    page = out / "index.html"
    page.write_text(render_page(figures, report, info, title or f"CARMA run report{': ' + scenario if scenario else ''}"))
    return page
