"""Report figures and the HTML page: written, non-empty PNGs, for a short run; and the
``carma sim run --record/--trace/--plots`` options end to end."""

from __future__ import annotations

import json

import pytest

from carma.bag import BagReader
from carma.cli import main
from carma.report.plots import FIGURES, topic_group

PNG = b"\x89PNG\r\n\x1a\n"


def test_sim_run_records_traces_and_plots(tmp_path, capsys):
    rec, trace, plots, report = tmp_path / "run.mcap", tmp_path / "trace", tmp_path / "plots", tmp_path / "r.json"
    code = main(["sim", "run", "platoon", "--duration", "3", "--record", str(rec), "--trace", str(trace),
                 "--plots", str(plots), "--report", str(report)])
    assert code == 0
    out = capsys.readouterr().out
    assert f"recording: {rec}" in out and "trace: 6 vehicles" in out and "plots:" in out
    info = BagReader(rec).info()
    assert info.has_summary and info.duration_s == pytest.approx(3.0, abs=0.11)
    assert len(list(trace.glob("*.csv"))) == 6
    for name in FIGURES:
        data = (plots / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, name
    page = (plots / "index.html").read_text()
    assert all(f"src='{name}'" in page for name in FIGURES)
    assert "platoon" in page and "Metrics (JSON)" in page
    assert json.loads((plots / "report.json").read_text())["scenario"] == "platoon"

    # carma report on the same recording, with the JSON report
    again = tmp_path / "again"
    assert main(["report", str(rec), "--out", str(again), "--json", str(report)]) == 0
    assert (again / "time_space.png").read_bytes().startswith(PNG)
    assert "veh1" in (again / "index.html").read_text()


def test_trace_without_record_leaves_no_recording(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["sim", "run", "cruise", "--duration", "2", "--trace", "trace"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace"]
    assert (tmp_path / "trace" / "veh1.csv").read_text().startswith("time_s,vehicle,kind,downtrack_m")


def test_record_options_are_checked_before_the_run(tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    assert main(["sim", "run", "cruise", "--record", str(tmp_path / "full")]) == 1
    assert "not an empty directory" in capsys.readouterr().err
    assert main(["sim", "run", "cruise", "--record-topics", "/veh1/*"]) == 1
    assert "--record-topics needs --record" in capsys.readouterr().err
    (tmp_path / "f").write_text("x")
    assert main(["sim", "run", "cruise", "--plots", str(tmp_path / "f")]) == 1
    assert "is a file, not a directory" in capsys.readouterr().err


def test_topic_groups():
    assert topic_group("/rosout") == "log (/rosout)"
    assert topic_group("/veh1/drivers/comms/inbound") == "V2X frames"
    assert topic_group("/sim/radio/tx") == "V2X frames"
    assert topic_group("/veh1/environment/mobility_path_inbound") == "V2X messages"
    assert topic_group("/veh1/drivers/gnss/fix") == "drivers"
    assert topic_group("/veh1/guidance/state") == "guidance"
    assert topic_group("/sim/world_state") == "world / device bus"


def test_a_recording_without_the_world_gives_message_counts(tmp_path):
    from carma.bag import Recorder
    from carma.msgs import carma_msgs
    from carma.report.html import write_report_page

    path = tmp_path / "live.mcap"
    with Recorder(path, flush_thread=False) as rec:
        for k in range(30):
            rec.write("/veh1/guidance/state", carma_msgs.GuidanceState(state_name="ENGAGED"), 0.1 * k)
    page = write_report_page(path, tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out").glob("*.png")) == ["message_counts.png"]
    assert "message_counts.png" in page.read_text()
