"""Multi-position calibration end to end: the firmware's solver (through `ibb-sim calibrate`)
against scipy.optimize.least_squares on identical averaged data, against the Cramer-Rao bound,
refusal of face-only sets, and a full static-cal scenario against its truth-sensor.json.

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
from ibb import bench_calibration as bc  # noqa: E402
from test_sim_cli import sim_path  # noqa: E402  (one locator for ibb-sim)


def calibrate_poses(raw, g, *extra):
    text = "".join(f"{a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in raw)
    return subprocess.run([str(sim_path()), "calibrate", "--poses", "-", "--gravity", f"{g:.17g}", "--json", *extra],
                          input=text, capture_output=True, text=True)


G = bc.normal_gravity(math.radians(45.4946), -7.0)


def test_gravity_model_matches_an_independent_series():
    # international gravity formula 1980 (series form) at sea level: agrees to ~1e-6 m/s^2
    lat = math.radians(45.4946)
    s, s2 = math.sin(lat), math.sin(2 * lat)
    series = 9.780327 * (1 + 0.0053024 * s * s - 0.0000058 * s2 * s2)
    assert abs(bc.normal_gravity(lat, 0.0) - series) < 2e-5
    r = calibrate_poses(np.tile([[0.0, 0.0, -9.8]], (10, 1)), 9.8)
    assert r.returncode == 1  # ten identical poses: unobservable, not a crash


@pytest.mark.parametrize("n", [12, 18, 24])
def test_c_dog_leg_agrees_with_scipy_oracle(n):
    sim = sim_path()
    sigma = 2.2 * bc.MG / math.sqrt(400)
    worst = 0.0
    for k in range(12):
        rng = np.random.default_rng([7, n, k])
        zeta, _, raw = bc.draw_problem(rng, n, G, sigma)
        out, zc = bc.c_solve(sim, raw, G)
        if zc is None:
            assert n == 12, "18 or 24 random orientations were refused"
            continue
        zo = bc.oracle(raw, G)
        worst = max(worst, float(np.max(bc.rel_diff(zc, zo))))
        # and both are near the truth: a wrong-but-identical pair would pass the line above
        assert np.all(np.abs(zc[0:3] - zeta[0:3]) < 3e-3)
        assert np.all(np.abs(zc[6:9] - zeta[6:9]) < 2 * bc.MG)
        # the eq. 7 residual and the reported norm errors are consistent with the oracle's solution
        f = bc.apply_eq5(zo, raw)
        rms = math.sqrt(np.mean((np.linalg.norm(f, axis=1) - G) ** 2))
        assert out["accel"]["rms_after"] == pytest.approx(rms, rel=1e-4, abs=1e-9)
    assert worst < 1e-6


@pytest.mark.parametrize("n", [12, 24])
def test_magnetometer_fit_agrees_with_scipy_and_the_truth(n):
    # the same C solver on magnetometer means (hard iron +-15 uT, soft iron +-5 % / +-3 deg) with
    # the field magnitude given (--ref)
    sim = sim_path()
    sigma = 0.25 / math.sqrt(400)
    worst = 0.0
    for k in range(10):
        rng = np.random.default_rng([8, n, k])
        zeta, _, raw = bc.draw_problem(rng, n, bc.MAG_F_UT, sigma, "mag")
        out, zc = bc.c_solve(sim, raw, bc.MAG_F_UT, "mag")
        if zc is None:
            assert n == 12, "24 random orientations were refused"
            continue
        assert out["accel"]["ref"] == bc.MAG_F_UT
        zo = bc.oracle(raw, bc.MAG_F_UT)
        worst = max(worst, float(np.max(bc.rel_diff(zc, zo))))
        assert np.all(np.abs(zc[0:3] - zeta[0:3]) < 3e-3)
        assert np.all(np.abs(zc[3:6] - zeta[3:6]) < 3e-3)
        assert np.all(np.abs(zc[6:9] - zeta[6:9]) < 0.1)  # uT
    assert worst < 1e-6


def test_magnetometer_errors_are_at_the_cramer_rao_bound():
    fig = bc.monte_carlo(sim_path(), 18, 40, seed0=3, kind="mag")
    assert fig["refused_unobservable"] == 0
    for what in ("scale_ppm", "misalign_arcmin", "bias_ut"):
        ratio = fig[f"{what}_rms"] / fig[f"crb_{what}_rms"]
        assert 0.7 < ratio < 1.4, (what, fig)


def test_errors_are_at_the_cramer_rao_bound():
    fig = bc.monte_carlo(sim_path(), 18, 60, seed0=3)
    assert fig["refused_unobservable"] == 0
    for what in ("scale_ppm", "misalign_arcmin", "bias_mg"):
        ratio = fig[f"{what}_rms"] / fig[f"crb_{what}_rms"]
        assert 0.7 < ratio < 1.4, (what, fig)
    assert fig["oracle_max_rel_diff"] < 1e-6


def test_six_faces_are_refused_and_the_misalignments_named():
    rng = np.random.default_rng(5)
    zeta = np.array([1.02, 0.99, 1.01, 0.01, -0.01, 0.005, 0.3, -0.2, 0.1])
    faces = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    raw = bc.forward_eq5(zeta, -G * np.vstack([faces, faces])) + rng.normal(0, 1e-4, (12, 3))
    r = calibrate_poses(raw, G)
    assert r.returncode == 1, r.stderr
    out = json.loads(r.stdout)
    assert out["ok"] is False
    assert out["undetermined"] == ["Mx", "My", "Mz"]
    # add one corner per misalignment pair: now it solves
    corners = np.array([[1, 1, 0], [1, 0, 1], [0, 1, 1]], float) / math.sqrt(2)
    raw2 = np.vstack([raw, bc.forward_eq5(zeta, -G * corners)])
    r2 = calibrate_poses(raw2, G)
    assert r2.returncode == 0, r2.stdout
    assert np.allclose(json.loads(r2.stdout)["accel"]["zeta"], zeta, atol=2e-4)


@pytest.mark.parametrize("text,msg", [
    ("1 2\n", "expected three numbers"),
    ("1 2 3 4\n", "trailing text"),
    ("1 2 nan\n", "expected three numbers"),
    ("", "need 10..32 finite poses, got 0"),
])
def test_bad_pose_input_is_one_line_error(text, msg):
    r = subprocess.run([str(sim_path()), "calibrate", "--poses", "-", "--gravity", "9.8"], input=text,
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_usage_errors():
    sim = str(sim_path())
    for args in (["calibrate"], ["calibrate", "--poses", "-"], ["calibrate", "x.ibb", "--lat", "95"],
                 ["calibrate", "--nope"], ["calibrate", "/nonexistent.ibb"]):
        r = subprocess.run([sim, *args], capture_output=True, text=True, input="")
        assert r.returncode == 2, args
        assert r.stderr.startswith("ibb-sim: calibrate:"), (args, r.stderr)


@pytest.fixture(scope="module")
def static_cal(tmp_path_factory):
    out = tmp_path_factory.mktemp("cal") / "static-cal.ibb"
    subprocess.run([sys.executable, str(ROOT / "tools" / "ibb-scenario"), "static-cal", "--out", str(out), "--seed",
                    "4"], check=True, capture_output=True)
    return out


def test_static_cal_scenario_recovers_the_truth(static_cal):
    fig = bc.scenario_figures(sim_path(), static_cal)
    assert fig["ok"]
    # 30 s flat, 25 orientations, flat again; the scenario never visits "+X down"
    assert fig["poses"] == 27
    assert fig["missing"] == ["+X"]
    # limited by the scenario's bias instability (0.5 mg) and temperature drift, not the solver
    assert fig["scale_ppm_max"] < 800
    assert fig["misalign_arcmin_max"] < 4
    assert fig["bias_mg_max"] < 3
    assert fig["norm_rms_after_mg"] < fig["norm_rms_before_mg"] / 10
    assert fig["gyro_bias_err_dps_max"] < 0.05
    # gyro scale/misalignment from the 25 turns (truth: SF errors of ~0.3-1.7 %, M ~0.5 deg)
    assert fig["gyro_rot_ok"]
    assert fig["gyro_rotations"] >= 24
    assert fig["gyro_scale_ppm_max"] < 4000
    assert fig["gyro_misalign_arcmin_max"] < 8
    before, after = fig["gyro_direction_rms_mrad_before_after"]
    assert after < before / 3
    # magnetometer from the same 27 orientations (truth: SF 1 +- 2 %, M +- 1 deg, B +- 15 uT); the
    # scenario's magnetometer has white noise only, so this is the solver's and the averaging's error
    mg = fig["mag_field_given"]
    assert mg["ok"] and mg["poses"] == 27
    assert mg["scale_ppm_max"] < 300
    assert mg["misalign_arcmin_max"] < 1.5
    assert mg["bias_ut_max"] < 0.02
    assert mg["norm_rms_after_ut"] < mg["norm_rms_before_ut"] / 100
    md = fig["mag_field_from_data"]
    assert md["ok"]
    assert md["misalign_arcmin_max"] == mg["misalign_arcmin_max"]  # M and B do not depend on the gain
    assert md["bias_ut_max"] == mg["bias_ut_max"]
    assert md["scale_ppm_max_vs_truth_over_k"] < 300
    got, want = md["field_ut_vs_true_times_k"]
    assert abs(got - want) < 0.02


def test_a_short_session_names_what_is_missing(tmp_path):
    out = tmp_path / "short.ibb"
    subprocess.run([sys.executable, str(ROOT / "tools" / "ibb-scenario"), "static-cal", "--out", str(out), "--seed",
                    "4", "--minutes", "1.5"], check=True, capture_output=True)
    r = subprocess.run([str(sim_path()), "calibrate", str(out), "--lat", "45.4946", "--json"], capture_output=True,
                       text=True)
    assert r.returncode == 1
    res = json.loads(r.stdout)
    assert res["ok"] is False
    assert 2 <= res["poses"] < 10
    captured = {o["name"] for o in res["orientations"]} - {"other"}
    assert len(set(res["missing"])) == len(res["missing"])
    assert not set(res["missing"]) & captured
    assert len(res["missing"]) + len(captured) == 26
    assert res["undetermined"]  # with a handful of poses something is undetermined
    odd = tmp_path / 'a "quoted" \\ name.ibb'
    odd.write_bytes(out.read_bytes())
    r2 = subprocess.run([str(sim_path()), "calibrate", str(odd), "--json"], capture_output=True, text=True)
    assert json.loads(r2.stdout)["log"] == str(odd)  # the path is escaped in the JSON
    txt = subprocess.run([str(sim_path()), "calibrate", str(out), "--lat", "45.4946"], capture_output=True, text=True)
    assert "not solvable: too few orientations" in txt.stdout
    assert "missing orientations (most useful first):" in txt.stdout
