"""`carma sim run` through the command line: report contents and one-line errors."""

import json
import subprocess
import sys


def carma(*args):
    return subprocess.run([sys.executable, "-m", "carma", *args], capture_output=True, text=True, timeout=120)


def test_sim_run_writes_the_report(tmp_path):
    report = tmp_path / "out.json"
    out = carma("sim", "run", "freeway_idm", "--duration", "5", "--seed", "2", "--report", str(report))
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("scenario freeway_idm (seed 2): 5.0 s simulated")
    data = json.loads(report.read_text())
    assert data["collisions"] == 0 and data["sim_time_s"] == 5.0 and data["wall_time_s"] > 0
    veh1 = data["vehicles"]["veh1"]
    for key in ("distance_m", "mean_speed_mps", "speed_tracking_rms_mps", "max_decel_mps2", "max_accel_mps2",
                "min_time_to_collision_s", "guidance_engaged_s", "downtrack_error_rms_m",
                "lane_index_correct_fraction"):
        assert key in veh1
    assert veh1["distance_m"] > 100


def test_unknown_scenario_is_a_one_line_error():
    out = carma("sim", "run", "no_such_scenario")
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == [out.stderr.strip()]
    assert out.stderr.startswith("error: no_such_scenario: no such scenario (shipped: ")


def test_bad_vehicle_config_names_the_argument_and_key():
    out = carma("sim", "run", "cruise", "--duration", "1", "--set", "veh1.guidance.max_accel_mps2=fast")
    assert out.returncode == 1
    line = out.stderr.strip()
    assert "\n" not in line
    assert "--set veh1.guidance.max_accel_mps2=fast" in line and "max_accel_mps2" in line and "expected a number" in line


def test_unknown_vehicle_in_set_is_rejected():
    out = carma("sim", "run", "cruise", "--duration", "1", "--set", "veh9.guidance.speed_cap_mps=20")
    assert out.returncode == 1
    assert "no CARMA vehicle 'veh9' in the scenario (CARMA vehicles: veh1)" in out.stderr
