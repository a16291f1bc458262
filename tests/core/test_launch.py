"""Launch files: validation, one process and several."""

import json
import socket
import subprocess
import sys

import pytest

from carma.core.errors import ConfigError
from carma.core.launch import load_launch_file, run_launch


def write(tmp_path, text):
    path = tmp_path / "launch.yaml"
    path.write_text(text)
    return path


def test_single_process_sim_launch(tmp_path):
    path = write(tmp_path, """
clock: sim
duration_s: 2
nodes:
  - {class: "carma.core.demo:Talker", name: talker, namespace: /demo, params: {period_s: 0.1}}
  - {class: "carma.core.demo:Listener", name: listener, namespace: /demo}
""")
    summary = run_launch(load_launch_file(path))
    assert summary["reports"]["/demo/talker"] == {"published": 20}
    assert summary["reports"]["/demo/listener"]["received"] == 20
    assert summary["sim_time_s"] == 2.0


def test_two_processes_over_zenoh(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = write(tmp_path, f"""
clock: wall
duration_s: 3
zenoh: {{hub: "tcp/127.0.0.1:{port}"}}
nodes:
  - {{class: "carma.core.demo:Listener", name: listener, namespace: /demo, process: a}}
  - {{class: "carma.core.demo:Talker", name: talker, namespace: /demo, process: b, params: {{period_s: 0.05}}}}
""")
    out = subprocess.run([sys.executable, "-m", "carma", "launch", str(path)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["children"] == {"b": 0}
    assert summary["reports"]["/demo/listener"]["received"] > 10
    assert summary["reports"]["/demo/talker"]["published"] > 10


@pytest.mark.parametrize("text, message", [
    ("nodes: []\n", "a non-empty list of nodes is required"),
    ("nodes:\n  - {name: x}\n", r"nodes\[0\]: key 'class'"),
    ("nodes:\n  - {class: 'nomodule_xyz:X', name: x}\n", "cannot import module 'nomodule_xyz'"),
    ("nodes:\n  - {class: 'carma.core.demo:Nope', name: x}\n", "has no attribute 'Nope'"),
    ("nodes:\n  - {class: 'carma.core.demo:Talker', name: x, colour: red}\n", "key 'colour': unknown key"),
    ("clock: sim\nnodes:\n  - {class: 'carma.core.demo:Talker', name: x}\n", "required when clock is sim"),
    ("transport: dds\nnodes:\n  - {class: 'carma.core.demo:Talker', name: x}\n", "'dds' is not one of"),
])
def test_launch_file_rejections(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError, match=message):
        launch = load_launch_file(path)
        run_launch(launch)


def test_cli_launch_error_is_one_line(tmp_path):
    path = write(tmp_path, "nodes: []\n")
    out = subprocess.run([sys.executable, "-m", "carma", "launch", str(path)], capture_output=True, text=True)
    assert out.returncode == 1
    assert out.stderr.startswith("error: ") and len(out.stderr.strip().splitlines()) == 1
