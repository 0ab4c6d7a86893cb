"""summary.json's `nav` block: the navigator's counters and its residual mounting estimate, read on
the demo drive with the IMU installed 2 deg pitched and 3 deg yawed while the header says level.

The estimate is checked against the scenario's true installation (tools/ibb-scenario --mount-rpy /
--header-mount-rpy); figures of the long drives are in docs/navigation.md.
"""
import json
import subprocess

import pytest

from test_sim_cli import ROOT, replay_quiet


def run_demo(tmp_path, header_rpy):
    log = tmp_path / "demo.ibb"
    subprocess.run([str(ROOT / "tools" / "ibb-scenario"), "demo", "--out", str(log), "--seed", "1",
                    "--mount-rpy", "0,2,3", "--header-mount-rpy", header_rpy],
                   check=True, capture_output=True, timeout=300)
    out = tmp_path / "out"
    res = replay_quiet(log, out)
    assert res.returncode == 0, res.stderr
    return json.loads((out / "summary.json").read_text())["nav"]


def test_wrong_header_mount_is_estimated(tmp_path):
    nav = run_demo(tmp_path, "0,0,0")
    assert nav["imu_ok"] is True
    assert nav["mount_updates"] > 100 and nav["mount_s"] > 30.0
    # the residual the header leaves: 2 deg pitch, 3 deg yaw; after about a minute of qualifying
    # driving the pitch is within 1 deg, the yaw (from the raw lateral specific force) within 0.3
    # (3.01 measured; the long drives of docs/navigation.md come within 0.2)
    assert nav["mount_pitch_deg"] == pytest.approx(2.0, abs=1.0)
    assert nav["mount_yaw_deg"] == pytest.approx(3.0, abs=0.3)
    assert nav["fixes_used"] > 60 and nav["filter_resets"] == 0


def test_right_header_mount_leaves_no_residual(tmp_path):
    nav = run_demo(tmp_path, "0,2,3")
    assert abs(nav["mount_pitch_deg"]) < 0.5
    assert abs(nav["mount_yaw_deg"]) < 0.5
    assert nav["speed_rejected"] == 0 and nav["jump_rejected"] == 0 and nav["far_resets"] == 0
