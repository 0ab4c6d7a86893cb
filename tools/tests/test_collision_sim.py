"""Collision detection end to end: a generated drive with one oblique 10 km/h impact and a door slam,
replayed by ibb-sim with --detector delta_v and paper; events.json fields, the eCall MSD of the
record decoded by tools/ibb/msd.py against the event's own position, and bad options.

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_sim_cli import ROOT, collision_segments, replay_quiet, sim_path  # noqa: E402  (shared helpers)

sys.path.insert(0, str(ROOT / "tools"))
from ibb import msd  # noqa: E402

SCENARIO = {
    "name": "collision-sim-test",
    "segments": [
        {"type": "stop", "duration_s": 15},
        {"type": "door_slam", "peak_g": 2.0, "side": "left", "hold_s": 3},
        *collision_segments(10, 45, to_kmh=36, cruise_s=8, rest_s=4),
    ],
}


@pytest.fixture(scope="module")
def drive(scenario_log):
    return scenario_log(SCENARIO, seed=3)


def replay(log, out, *extra):
    r = replay_quiet(log, out, *extra)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "events.json").read_text()), json.loads((out / "summary.json").read_text())


def truth_collision(log):
    lines = Path(f"{log}.events.csv").read_text().splitlines()
    rows = [ln.split(",") for ln in lines[1:]]
    return [r for r in rows if r[1] == "collision"]


def test_delta_v_mode_detects_the_impact_with_its_record_and_msd(drive, tmp_path):
    events, summary = replay(drive, tmp_path / "dv", "--detector", "delta_v")
    (c,) = truth_collision(drive)
    assert len(events) == 1, events
    ev = events[0]
    assert ev["trigger"] == "delta_v"
    assert abs(ev["t_s"] - float(c[0])) < 0.05
    assert ev["tier"] == 0 and ev["trigger_kmh"] == 4.5
    assert ev["delta_v_kmh"] == pytest.approx(10.0, abs=1.0)
    assert ev["delta_v_lon_kmh"] < -5.0 and ev["delta_v_lat_kmh"] < -5.0  # front-right impact
    assert ev["record_seq"] == 1
    assert summary["event_records"]["stored"] == 1 and summary["event_records"]["in_flash"] == 1
    assert summary["records"]["imu"] > 0
    m = msd.decode(bytes.fromhex(ev["msd_hex"]))
    s = m["msdStructure"]
    assert m["length"] <= 140
    assert s["control"]["automaticActivation"] is True and s["control"]["testCall"] is False
    assert s["control"]["positionCanBeTrusted"] is (ev["nav_state"] == "GNSS")
    assert s["latitude_deg"] == pytest.approx(ev["lat_deg"], abs=1.5e-7)   # 1 mas = 2.8e-7 deg
    assert s["longitude_deg"] == pytest.approx(ev["lon_deg"], abs=1.5e-7)
    assert s["vehicleDirection"] == round((ev["heading_deg"] % 360) / 2) % 180
    assert s["timestamp"] > 1.7e9  # 2024 UTC from the receiver
    assert "recentVehicleLocationN1" in s and "recentVehicleLocationN2" in s


def test_paper_mode_is_selected_and_named(drive, tmp_path):
    events, _ = replay(drive, tmp_path / "paper", "--detector", "paper")
    for ev in events:
        assert ev["trigger"] == "paper"
        assert ev["trigger_kmh"] is None


def test_bad_detector_option_is_one_line_and_exit_2(drive, tmp_path):
    r = subprocess.run([str(sim_path()), "replay", str(drive), "--out", str(tmp_path / "x"), "--detector", "foo"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--detector" in r.stderr


def test_plot_draws_the_event_traces(drive, tmp_path):
    out = tmp_path / "dv"
    replay(drive, out, "--detector", "delta_v")
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "ibb-plot"), str(out), "--out-dir", str(tmp_path / "p")],
                       capture_output=True, text=True, cwd=str(ROOT))
    assert r.returncode == 0, r.stderr
    names = [Path(p).name for p in r.stdout.split()]
    assert names == ["track.png", "errors.png", "map.html", "events.png"]
    with open(tmp_path / "p" / "events.png", "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
