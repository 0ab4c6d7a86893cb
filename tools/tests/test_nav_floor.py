"""tools/ibb/nav_floor.py: the outage lower bound, checked against closed forms of the error model
it integrates, and the bench's use of it."""
import json
import math

import pytest

from ibb import nav_floor as nf
from ibb import bench_navigation as bn

G = nf.G


def only(**over):
    """A unit with every error source off except the ones given."""
    p = {k: 0.0 for k in nf.default_params()}
    p.update(accel_gm_tau_s=300.0, gyro_gm_tau_s=200.0)
    p.update(over)
    return p


def test_angle_random_walk_alone_gives_the_textbook_along_track_growth():
    # pitch random walk N: along-track position error g N sqrt(t^5 / 20); cross-track v N sqrt(t^3/3)
    sigma = 0.41 * math.pi / 180              # the scenario's gyro noise per 200 Hz read
    n = sigma / math.sqrt(nf.EPOCH_HZ)
    v = 15.0
    got = nf.outage_sigmas(only(gyro_sigma_per_sample=sigma), v, [10, 30, 60], nhc_sigma_mps=None)
    for t in (10, 30, 60):
        assert got[t][0] == pytest.approx(G * n * math.sqrt(t ** 5 / 20.0), rel=1e-6)
        assert got[t][1] == pytest.approx(v * n * math.sqrt(t ** 3 / 3.0), rel=1e-6)


def test_velocity_random_walk_and_quantization():
    sigma, step = 0.03, 0.04
    n = math.hypot(sigma, step / math.sqrt(12)) / math.sqrt(nf.EPOCH_HZ)
    got = nf.outage_sigmas(only(accel_sigma_per_sample=sigma, accel_step_mps2=step), 20.0, [30],
                           nhc_sigma_mps=None)
    assert got[30.0][0] == pytest.approx(n * math.sqrt(30 ** 3 / 3.0), rel=1e-6)
    assert got[30.0][1] == 0.0


def test_gauss_markov_gyro_bias_matches_its_integral():
    # pitch error = int b, b a stationary Gauss-Markov (started at 0 here: the bias is known at the
    # entry); for t << tau it is a random walk of density 2 sigma^2 / tau: var x = g^2 q t^7 / 252
    s, tau = 1e-4, 1e7
    q = 2 * s * s / tau
    got = nf.outage_sigmas(only(gyro_gm_sigma=s, gyro_gm_tau_s=tau), 10.0, [60], nhc_sigma_mps=None)
    assert got[60.0][0] == pytest.approx(G * math.sqrt(q * 60 ** 7 / 252.0), rel=1e-4)


def test_no_error_sources_no_error_and_the_constraint_never_hurts():
    assert nf.outage_sigmas(only(), 15.0, [60])[60.0] == (0.0, 0.0)
    p = nf.default_params()
    for v in (10.0, 20.0):
        free = nf.outage_sigmas(p, v, [10, 30, 60], nhc_sigma_mps=None)
        nhc = nf.outage_sigmas(p, v, [10, 30, 60])
        for t in (10, 30, 60):
            assert nhc[t][0] < free[t][0]
    # with only the gyro noise, an exact vertical constraint and an exact vertical channel hold the
    # pitch: the along-track error nearly vanishes
    arw = only(gyro_sigma_per_sample=0.41 * math.pi / 180)
    assert nf.outage_sigmas(arw, 15.0, [60])[60.0][0] < 0.05 * nf.outage_sigmas(
        arw, 15.0, [60], nhc_sigma_mps=None)[60.0][0]


def test_times_must_be_positive():
    with pytest.raises(ValueError):
        nf.outage_sigmas(nf.default_params(), 10.0, [0])


def test_probability_within_a_radius():
    # equal sigmas: Rayleigh; one sigma zero: the one-dimensional Gaussian
    for r, s in ((1.0, 1.0), (3.0, 1.6), (0.5, 2.0)):
        assert nf.p_within(r, s, s) == pytest.approx(1 - math.exp(-r * r / (2 * s * s)), abs=1e-7)
        assert nf.p_within(r, s, 0.0) == pytest.approx(math.erf(r / (s * math.sqrt(2))), abs=1e-7)
    assert nf.p_within(0.0, 1.0, 1.0) == 0.0


def test_worst_of_identical_tunnels():
    s, n = 2.0, 12
    w = nf.worst_of([(s, s)] * n, 5.0)
    assert w["p_all_within_target"] == pytest.approx((1 - math.exp(-25 / (2 * s * s))) ** n, abs=1e-4)
    median = s * math.sqrt(-2 * math.log(1 - 0.5 ** (1 / n)))
    assert w["worst_median_m"] == pytest.approx(median, abs=0.01)


def test_parameters_come_from_the_scenarios_own_unit(scenario_log):
    log = scenario_log({"name": "floor", "segments": [{"type": "stop", "duration_s": 2}]}, 3)
    doc = json.loads(open(f"{log}.truth-sensor.json").read())["sensors"]
    p = nf.params_from_truth_sensor(f"{log}.truth-sensor.json")
    assert p["gyro_sigma_per_sample"] == doc["gyro"]["noise_sigma_per_sample"]
    assert p["accel_gm_sigma"] == doc["accel"]["bias_gm_sigma"]
    assert p["gyro_gm_tau_s"] == doc["gyro"]["bias_gm_tau_s"]
    # and the defaults describe the same generator
    d = nf.default_params()
    for k in ("gyro_sigma_per_sample", "accel_sigma_per_sample", "accel_gm_sigma", "gyro_gm_sigma"):
        assert d[k] == pytest.approx(p[k], rel=1e-6)


def test_bench_floor_figures_for_its_tunnels(scenario_log):
    log = scenario_log({"name": "floor", "segments": [{"type": "stop", "duration_s": 2}]}, 1)
    f = bn.floor_figures(f"{log}.truth-sensor.json")
    for d in bn.OUTAGE_S:
        k = f"floor_outage_{d}s"
        assert f[f"{k}_speeds_kmh"] == [bn.tunnel_kmh(r, d) for r in range(bn.OUTAGE_REPEATS)]
        # slower tunnels lose the pitch reference of the vertical constraint sooner
        sig = dict(zip(f[f"{k}_speeds_kmh"], f[f"{k}_sigma_along_m"]))
        assert sig[50] > sig[80]
        assert f[f"{k}_pooled4_p_within_target"] <= f[f"{k}_p_within_target"]
        assert f[f"{k}_pooled4_worst_median_m"] >= f[f"{k}_worst_median_m"]


def test_receiver_floor_between_the_two_limits():
    alone = math.hypot(1.6, 0.35)
    # the motion unknown from fix to fix: each fix stands alone, the receiver's own error
    assert nf.receiver_floor(1.6, 120.0, 0.35, 1e3) == pytest.approx(alone, rel=1e-3)
    # the motion nearly exact: the fixes average the correlated error away
    assert nf.receiver_floor(1.6, 120.0, 0.35, 1e-3) < 0.2 * alone
    # and the better the velocity, the smaller the error
    v = [nf.receiver_floor(1.6, 120.0, 0.35, s) for s in (0.02, 0.05, 0.1, 0.2)]
    assert v == sorted(v) and v[-1] < alone


def test_bench_reports_what_the_60s_bound_depends_on(scenario_log):
    log = scenario_log({"name": "floor", "segments": [{"type": "stop", "duration_s": 2}]}, 1)
    f = bn.floor_figures(f"{log}.truth-sensor.json")
    base = f["floor_outage_60s_pooled4_worst_median_m"]
    assert f["floor_outage_60s_pooled4_worst_median_m_accel_gm_0.1mg"] < \
        f["floor_outage_60s_pooled4_worst_median_m_accel_gm_0.25mg"] < base
    assert f["floor_outage_60s_pooled4_worst_median_m_nhc_0.5mps"] > base
    assert f["floor_receiver_modelled_sigma_axis_m"] < f["floor_receiver_alone_sigma_axis_m"]
