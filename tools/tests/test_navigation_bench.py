"""The navigation filter end to end on a short configuration (the full figures come from
`./tools/bench navigation`, docs/navigation.md): the `demo` drive (open sky, a 52 s tunnel) replayed
through the firmware, scored with tools/ibb/bench_navigation.py; and that bench's own pieces (the
receiver-only reference, the calibrated copy of a log).

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
from ibb import bench_navigation as bn  # noqa: E402
from ibb import eval as ibb_eval  # noqa: E402
from ibb import log as ibblog  # noqa: E402
from test_sim_cli import sim_path as _sim_path  # noqa: E402  (shared locator)


def sim_path():
    return _sim_path(("host-release", "host"))   # a 3 min drive: the release build first


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    d = tmp_path_factory.mktemp("navdemo")
    lp = d / "demo.ibb"
    subprocess.run([sys.executable, str(ROOT / "tools" / "ibb-scenario"), "demo", "--out", str(lp), "--seed", "3"],
                   check=True, capture_output=True)
    return lp


def replay(lp, out):
    subprocess.run([str(sim_path()), "replay", str(lp), "--out", str(out), "--quiet", "--no-progress"],
                   check=True, capture_output=True)


def test_receiver_fixes_are_read_back_at_their_epochs(demo):
    fx = bn.gnss_fixes(demo)
    info = json.loads(Path(f"{demo}.truth-sensor.json").read_text())["info"]
    assert len(fx) == info["gnss"]["valid_fixes"]
    # 1 Hz epochs on whole seconds of the scenario clock
    assert np.allclose(fx[:, 0], np.round(fx[:, 0]), atol=1e-6)
    truth = ibb_eval.load_truth(f"{demo}.truth.csv")
    tr = ibb_eval.interp_truth(truth, fx[:, 0])
    err = ibb_eval.horizontal_distance(fx[:, 1], fx[:, 2], tr["lat_deg"], tr["lon_deg"])
    # the receiver model: 1.6 m per axis Gauss-Markov plus 0.35 m white in open sky
    assert 0.5 < float(np.sqrt(np.mean(err ** 2))) < 8.0


def test_filter_tracks_the_receiver_in_open_sky_and_bridges_the_tunnel(demo, tmp_path):
    out = tmp_path / "run"
    replay(demo, out)
    s = bn.score(demo, out)
    # A 2.5 min drive whose open sky includes the re-convergence after the tunnel: seed 3 measured
    # 2.66 m against the receiver's 2.41 m (the 30 min `ideal` drive of the bench: 2.07 against 2.38).
    assert s["open_sky_rms_m"] <= 1.25 * s["gnss_only_rms_m"], s
    (tunnel,) = s["_outages"]
    assert tunnel["duration_s"] > 40
    # the foundation's 2-D dead reckoning was ~300 m off here; the EKF measured 6 m on seed 1
    assert float(np.nanmax(tunnel["err"])) < 25.0
    track = ibb_eval.load_track(str(out / "track.csv"))
    states = set(track["state"])
    assert {"GNSS", "DR"} <= states
    # the covariance grows through the tunnel (the standstill after the collision holds it)
    sig = tunnel["sig"]
    assert sig.max() > 2.0 * sig[0]


def test_calibrated_copy_carries_the_true_calibration(demo):
    cal = bn.calibrated_copy(demo)
    sens = json.loads(Path(f"{demo}.truth-sensor.json").read_text())["sensors"]
    a, b = ibblog.read_log(demo), ibblog.read_log(cal)
    c = sens["gyro"]["calibration_eq5"]
    want = list(c["SF"]) + list(c["M"]) + list(c["B"])
    assert np.allclose(b.header.cal_gyro, want, rtol=1e-6, atol=1e-9)
    assert a.header.cal_gyro == ibblog.IDENTITY_CAL
    assert len(a.imu) == len(b.imu) and np.array_equal(a.imu["accel"], b.imu["accel"])
    assert Path(f"{cal}.truth.csv").exists()


def test_outage_scenario_has_the_nominal_tunnels():
    doc = bn._outage_scenario()
    envs = [s["env"] for s in doc["segments"] if s["type"] == "env"]
    assert envs.count("tunnel") == len(bn.OUTAGE_S) * bn.OUTAGE_REPEATS
    outs = [{"duration_s": d + 0.7, "t": np.array([0.0, d / 2, d]), "err": np.array([1.0, 2.0, 3.0 + d])}
            for d in bn.OUTAGE_S]
    fig = bn._outage_figures(outs)
    for d in bn.OUTAGE_S:
        assert fig[f"outage_{d}s_max_m"] == pytest.approx(3.0 + d)
        assert fig[f"outage_{d}s_n"] == 1
    assert math.isfinite(fig["outage_60s_rms_m"])


def test_bench_figures_of_a_drive_with_a_tunnel(demo, tmp_path, monkeypatch):
    # the pieces suite() assembles: the harsh-style whole-drive figures and the per-tunnel outage
    # figures with the entry error, the drift and the receiver's error at its last fix
    monkeypatch.setattr(bn.bench, "BENCH_DIR", tmp_path)
    monkeypatch.setenv("IBB_SIM", str(sim_path()))
    fig = {}
    bn._harsh(fig, demo, 3)
    assert fig["harsh_tunnel1_s"] > 30 and np.isfinite(fig["harsh_tunnel1_max_m"])
    assert 0 < fig["harsh_horizontal_rms_m"] < 20
    s = bn.score(demo, tmp_path / "nav-harsh-3")
    o = bn._outage_figures(s["_outages"])
    d = max(x for x in bn.OUTAGE_S if x <= fig["harsh_tunnel1_s"] + 0.5)
    assert o[f"outage_{d}s_n"] == 1
    # the error at the entry plus what dead reckoning added bounds the maximum
    assert o[f"outage_{d}s_max_m"] <= o[f"outage_{d}s_entry_max_m"] + o[f"outage_{d}s_drift_max_m"] + 1e-6
    assert 0 < o[f"outage_{d}s_receiver_entry_max_m"] < 10
