"""Report figures (PNG, matplotlib's Agg backend: no display needed).

From a recording's time series (:func:`carma.bag.export.build_series`) and its message
log:

- ``time_space.png``: downtrack against time for every vehicle (CARMA vehicles coloured
  and labelled, traffic in grey), the classic time-space diagram of traffic flow;
- ``speed.png``: speed profiles (CARMA vehicles, with their commanded speed dashed);
- ``platoon_gaps.png``: per platoon follower, the true gap to the vehicle ahead and the
  gap policy's desired gap (top), and the spacing error (bottom);
- ``acceleration.png``: true accelerations of the CARMA vehicles;
- ``message_counts.png``: messages per second over time, per topic group (V2X frames,
  sensors, guidance, world, logs ...).

Each function returns the path written; :func:`write_figures` writes them all.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # before pyplot loads: no display is needed or touched
import matplotlib.pyplot as plt

from carma.bag.export import VehicleSeries, build_series
from carma.bag.reader import BagReader

__all__ = [
    "FIGURES",
    "accelerations",
    "message_counts",
    "platoon_gaps",
    "speed_profiles",
    "time_space",
    "write_figures",
]

FIGURES = ("time_space.png", "speed.png", "platoon_gaps.png", "acceleration.png", "message_counts.png")
_DPI = 100


def _carma(series: dict[str, VehicleSeries]) -> list[VehicleSeries]:
    return [s for _, s in sorted(series.items()) if s.kind == "carma"]


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def _nan_none(values: list[float]) -> list[float]:
    return [math.nan if v is None else v for v in values]


def time_space(series: dict[str, VehicleSeries], path: Path, title: str = "") -> Path:
    """Top: downtrack against time for every vehicle.  Bottom (when CARMA vehicles drive):
    each CARMA vehicle's downtrack relative to the front one's, where a platoon's spacing
    and a disturbance travelling down it are visible at any road length."""
    carma = _carma(series)
    rows = 2 if len(carma) > 1 else 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 4.2 * rows), sharex=True, squeeze=False)
    ax = axes[0][0]
    for _, s in sorted(series.items()):
        c = s.columns
        if s.kind == "carma":
            ax.plot(c["time_s"], c["downtrack_m"], linewidth=1.6, label=s.vehicle)
        else:
            ax.plot(c["time_s"], c["downtrack_m"], color="0.7", linewidth=0.7)
    ax.set_ylabel("downtrack [m]")
    ax.set_title(f"time-space diagram{': ' + title if title else ''}")
    ax.grid(True, alpha=0.3)
    if carma:
        ax.legend(loc="upper left", fontsize="small")
    if rows == 2:
        front = max(carma, key=lambda s: s.columns["downtrack_m"][0] if s.columns["downtrack_m"] else -math.inf)
        ref = dict(zip(front.columns["time_s"], front.columns["downtrack_m"]))
        rel = axes[1][0]
        for s in carma:
            c = s.columns
            pairs = [(t, x - ref[t]) for t, x in zip(c["time_s"], c["downtrack_m"]) if t in ref]
            if pairs:
                rel.plot([p[0] for p in pairs], [p[1] for p in pairs], linewidth=1.3, label=s.vehicle)
        rel.set_ylabel(f"downtrack - {front.vehicle}'s [m]")
        rel.set_title(f"relative to the front CARMA vehicle ({front.vehicle})")
        rel.grid(True, alpha=0.3)
        axes[-1][0].set_xlabel("time [s]")
    else:
        ax.set_xlabel("time [s]")
    return _save(fig, path)


def speed_profiles(series: dict[str, VehicleSeries], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for s in _carma(series) or list(series.values())[:10]:
        c = s.columns
        line, = ax.plot(c["time_s"], c["speed_mps"], linewidth=1.3, label=s.vehicle)
        if any(not math.isnan(v) for v in c["cmd_speed_mps"]):
            ax.plot(c["time_s"], _nan_none(c["cmd_speed_mps"]), linestyle="--", linewidth=0.9,
                    color=line.get_color())
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title("speed (solid: true, dashed: commanded)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def platoon_gaps(series: dict[str, VehicleSeries], path: Path) -> Path:
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    followers = [s for s in _carma(series) if any(not math.isnan(v) for v in s.columns["desired_gap_m"])]
    for s in followers:
        c = s.columns
        line, = top.plot(c["time_s"], c["gap_m"], linewidth=1.3, label=f"{s.vehicle} gap")
        top.plot(c["time_s"], c["desired_gap_m"], linestyle="--", linewidth=0.9, color=line.get_color())
        bottom.plot(c["time_s"], c["spacing_error_m"], linewidth=1.2, color=line.get_color(), label=s.vehicle)
    if not followers:
        top.text(0.5, 0.5, "no platoon followers in this recording", ha="center", va="center",
                 transform=top.transAxes)
    top.set_ylabel("gap [m]")
    top.set_title("platoon followers: true gap (solid) and desired gap (dashed)")
    bottom.set_ylabel("spacing error [m]")
    bottom.set_xlabel("time [s]")
    bottom.axhline(0.0, color="k", linewidth=0.6)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        if followers:
            ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def accelerations(series: dict[str, VehicleSeries], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for s in _carma(series) or list(series.values())[:10]:
        ax.plot(s.columns["time_s"], s.columns["accel_mps2"], linewidth=1.1, label=s.vehicle)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("acceleration [m/s²]")
    ax.set_title("true acceleration")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def topic_group(topic: str) -> str:
    """A coarse group for the message-count figure."""
    if topic == "/rosout":
        return "log (/rosout)"
    if topic.startswith("/sim/radio") or "/sim/radio/" in topic or "/drivers/comms/" in topic:
        return "V2X frames"
    if topic.startswith("/sim/") or "/sim/" in topic:
        return "world / device bus"
    if "/mobility_" in topic or "bsm_inbound" in topic or "spat_inbound" in topic or "map_inbound" in topic:
        return "V2X messages"
    if "/drivers/" in topic:
        return "drivers"
    if "/environment/" in topic or topic.endswith(("/tf", "/tf_static")):
        return "environment"
    if "/guidance/" in topic:
        return "guidance"
    return "other"


def message_counts(reader: BagReader, path: Path, bin_s: float = 1.0) -> Path:
    origin = reader.clock_start_s()
    bins: dict[str, dict[int, int]] = {}
    groups: dict[str, str] = {}
    for m in reader.messages():
        group = groups.get(m.topic)
        if group is None:
            group = groups[m.topic] = topic_group(m.topic)
        k = int((m.log_time_s - origin) // bin_s)
        per = bins.setdefault(group, {})
        per[k] = per.get(k, 0) + 1
    fig, ax = plt.subplots(figsize=(8, 4.5))
    last = max((max(v) for v in bins.values() if v), default=0)
    xs = [k * bin_s for k in range(last + 1)]
    for group in sorted(bins):
        per = bins[group]
        ax.plot(xs, [per.get(k, 0) / bin_s for k in range(last + 1)], drawstyle="steps-post",
                linewidth=1.2, label=group)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("messages per second")
    ax.set_title("message counts over time")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def write_figures(bag: str | Path | BagReader, out_dir: str | Path, title: str = "") -> dict[str, Path]:
    """Write the figures of :data:`FIGURES` into ``out_dir``; returns name -> path.  A
    recording without the world's topics (``carma bag record`` of a system without a
    simulated world) gives the message counts only."""
    from carma.bag.errors import BagError

    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        series = build_series(reader)
    except BagError:
        series = None
    if not title:
        title = reader.read_metadata().get("carma", {}).get("scenario", "")
    figures: dict[str, Path] = {}
    if series is not None:
        figures["time_space.png"] = time_space(series, out / "time_space.png", title)
        figures["speed.png"] = speed_profiles(series, out / "speed.png")
        figures["platoon_gaps.png"] = platoon_gaps(series, out / "platoon_gaps.png")
        figures["acceleration.png"] = accelerations(series, out / "acceleration.png")
    figures["message_counts.png"] = message_counts(reader, out / "message_counts.png")
    return figures
