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


# ---- the informed bound: the entry state learnt from the receiver and the constraints ----------

def _cruise(v_mps=18.0, t_end=700.0):
    """Stopped 5 s, then up to v_mps in 10 s and on at v_mps."""
    return [0.0, 5.0, 15.0, t_end], [0.0, 0.0, v_mps, v_mps]


def _open(**over):
    from ibb.scenario.gnss_model import ENV
    return {"open": dict(ENV["open"], **over), "tunnel": ENV["tunnel"], "reacq_s": 2.0}


def test_informed_with_a_perfect_unit_averages_the_white_fixes():
    # nothing moves the errors (perfect unit, exact start but the position), the receiver has only
    # white error: the position is the mean of the fixes, sigma = (1/100^2 + N / 0.35^2)^-1/2
    zero = {k: 0.0 for k in ("u", "w", "th", "psi", "ex", "eh", "ey")}
    got = nf.informed_sigmas(only(), [0.0, 100.0], [15.0, 15.0], [(50.05, 70.0)], [10],
                             rx_env=_open(sig_h=0.0, sig_v=0.0), p0_sigma=zero)
    want = 1.0 / math.sqrt(1e-4 + 51 / 0.35 ** 2)      # the fixes at t = 0, 1, ... 50 s
    assert len(got) == 1 and got[0][:2] == (50.05, 10)
    assert got[0][2] == pytest.approx(want, rel=1e-9)
    assert got[0][3] == pytest.approx(want, rel=1e-9)


def test_informed_correlated_receiver_error_is_not_averaged_away():
    # the same, but the error is the receiver's 120 s Gauss-Markov: 51 fixes know the position only
    # to about the correlated part
    zero = {k: 0.0 for k in ("u", "w", "th", "psi")}
    got = nf.informed_sigmas(only(), [0.0, 100.0], [15.0, 15.0], [(50.05, 70.0)], [10],
                             rx_env=_open(), p0_sigma=zero)
    assert 0.6 * 1.6 < got[0][2] < 1.6


def test_informed_bound_lies_above_the_exact_entry_floor():
    # starting the tunnel from what the fixes taught can only be worse than starting it exact
    p = nf.default_params()
    t, v = _cruise()
    got = {d: (a, c) for _, d, a, c in nf.informed_sigmas(p, t, v, [(600.05, 661.0)], [10, 30, 60])}
    floor = nf.outage_sigmas(p, 18.0, [10, 30, 60])
    for d in (10, 30, 60):
        assert got[d][0] > floor[float(d)][0]
        assert got[d][1] > floor[float(d)][1]


def test_informed_even_a_perfect_receiver_leaves_the_tilt_bias_split():
    # exact fixes give the along-track acceleration (g x pitch - x bias), not its two terms: the
    # entry still costs about 40 % at 30 s over the exact-entry floor
    p = nf.default_params()
    t, v = _cruise()
    rx = _open(sig_h=0.0, sig_v=0.0, white=1e-3, vel=1e-3)
    got = {d: a for _, d, a, _ in nf.informed_sigmas(p, t, v, [(600.05, 661.0)], [30, 60], rx_env=rx)}
    floor = nf.outage_sigmas(p, 18.0, [30, 60])
    assert got[30] > 1.3 * floor[30.0][0]
    assert got[60] > 1.2 * floor[60.0][0]


def test_informed_bound_grows_with_the_accelerometer_bias_instability():
    p = nf.default_params()
    t, v = _cruise()
    s = [nf.informed_sigmas(dict(p, accel_gm_sigma=m * 1e-3 * G), t, v, [(600.05, 661.0)], [60])[0][2]
         for m in (0.1, 0.25, 0.5)]
    assert s == sorted(s) and s[0] < 0.8 * s[-1]


def test_informed_refuses_a_profile_without_increasing_times():
    with pytest.raises(ValueError, match="increasing"):
        nf.informed_sigmas(nf.default_params(), [0.0, 0.0], [1.0, 1.0], [], [10])


def test_bench_informed_figures_for_a_drive_with_a_tunnel(scenario_log):
    log = scenario_log({"name": "informed", "segments": [
        {"type": "env", "env": "open"}, {"type": "stop", "duration_s": 5},
        {"type": "accelerate", "to_kmh": 50}, {"type": "cruise", "duration_s": 40},
        {"type": "env", "env": "tunnel"}, {"type": "cruise", "duration_s": 11},
        {"type": "env", "env": "open"}, {"type": "cruise", "duration_s": 5}]}, 1)
    f = bn.informed_figures(log)
    k = "bound_informed_outage_10s"
    assert len(f[f"{k}_sigma_along_m"]) == 1 and "bound_informed_outage_30s_rms_m" not in f
    a, c = f[f"{k}_sigma_along_m"][0], f[f"{k}_sigma_cross_m"][0]
    assert f[f"{k}_rms_m"] == pytest.approx(math.hypot(a, c), abs=0.01)
    # after 50 s of fixes the entry is about the receiver's own error
    assert 0.5 < a < 3.0 and 0.5 < c < 3.0
    assert f[f"{k}_pooled4_p_within_target"] <= f[f"{k}_p_within_target"]
    assert f[f"{k}_pooled4_p_within_target_accel_gm_0.1mg"] >= f[f"{k}_pooled4_p_within_target"]
