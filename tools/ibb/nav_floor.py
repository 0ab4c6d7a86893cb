"""Lower bound of the dead-reckoning error through a GNSS outage, for the scenario's sensor model.

A linear covariance analysis (no firmware code): the error of the *optimal* filter that knows the
exact state at the tunnel entry and has an exact non-holonomic constraint, on a straight level road
at constant speed. Any real filter starts the outage with some error and has the same or less
information inside the tunnel, so its error covariance at time t is at least this one (for the
linear-Gaussian model); the value at the end of the window is also a lower bound of the window's
maximum. The bench (tools/ibb/bench_navigation.py) reports it beside the measured outage figures so
that a target can be compared with what the sensors allow.

Error states (along-track x, u; vertical velocity w; pitch th; y gyro bias bg; x/z accelerometer
biases ax, az; cross-track y, heading psi, z gyro bias bgz):

    x' = u      u' = -g th + ax + n_a     w' = az + n_a      th' = bg + n_g
    bg' = -bg/tau_g + w_bg      ax' = -ax/tau_a + w_ax        az' = -az/tau_a + w_az
    y' = v psi  psi' = bgz + n_g          bgz' = -bgz/tau_g + w_bgz

n_a, n_g: velocity / angle random walk (the scenario's per-sample white noise read at 200 Hz, plus
the accelerometer's quantization step / sqrt(12)); the biases are the scenario's first-order
Gauss-Markov bias instability (sigma, tau); w_* their driving noise 2 sigma^2 / tau. The vertical
non-holonomic constraint observes the body-frame vertical velocity w - v th (sigma `nhc_sigma_mps`,
at `nhc_hz`); the lateral constraint makes the cross-track velocity error exactly v psi (which the
model already assumes). Left out, because the bound assumes them known: the temperature drift (a
known coefficient and a measured temperature make it deterministic), scale factors and
misalignments (calibrated; they do not act on a straight road at constant speed), roll and the
lateral accelerometer bias (observed by the lateral constraint).
"""
from __future__ import annotations

import json
import math

import numpy as np
from scipy import integrate, linalg, optimize

G = 9.80665
EPOCH_HZ = 200.0
ACCEL_STEP_MPS2 = 4e-3 * G  # LSM303DLHC +-8 g, 12-bit: 4 mg per count (docs/drivers.md)

N_STATES = 10
IX, IU, IW, ITH, IBG, IAX, IAZ, IY, IPSI, IBGZ = range(N_STATES)


def default_params() -> dict:
    """The scenario generator's unit (tools/ibb/scenario/imu_model.py draw_sensors)."""
    acc_sigma = 220e-6 * G * math.sqrt(400 / 2.0)
    gyr_sigma = 0.03 * math.pi / 180 * math.sqrt(380 / 2.0)
    return {"accel_sigma_per_sample": acc_sigma, "gyro_sigma_per_sample": gyr_sigma,
            "accel_gm_sigma": 0.5e-3 * G, "accel_gm_tau_s": 300.0,
            "gyro_gm_sigma": 0.01 * math.pi / 180, "gyro_gm_tau_s": 200.0,
            "accel_step_mps2": ACCEL_STEP_MPS2}


def params_from_truth_sensor(path) -> dict:
    """The same parameters from a scenario's LOG.truth-sensor.json."""
    with open(path, encoding="utf-8") as f:
        s = json.load(f)["sensors"]
    if s.get("perfect_sensors"):
        return {k: 0.0 for k in default_params()} | {"accel_gm_tau_s": 300.0, "gyro_gm_tau_s": 200.0}
    p = default_params()
    p.update(accel_sigma_per_sample=s["accel"]["noise_sigma_per_sample"],
             gyro_sigma_per_sample=s["gyro"]["noise_sigma_per_sample"],
             accel_gm_sigma=s["accel"]["bias_gm_sigma"], accel_gm_tau_s=s["accel"]["bias_gm_tau_s"],
             gyro_gm_sigma=s["gyro"]["bias_gm_sigma"], gyro_gm_tau_s=s["gyro"]["bias_gm_tau_s"])
    return p


def random_walks(p: dict) -> tuple[float, float]:
    """(velocity random walk m/s/sqrt(s), angle random walk rad/sqrt(s)) of 200 Hz reads."""
    q_step = p["accel_step_mps2"] / math.sqrt(12.0)
    vrw = math.hypot(p["accel_sigma_per_sample"], q_step) / math.sqrt(EPOCH_HZ)
    arw = p["gyro_sigma_per_sample"] / math.sqrt(EPOCH_HZ)
    return vrw, arw


def model(p: dict, speed_mps: float):
    """Continuous (F, diag Q) of the error model above."""
    vrw, arw = random_walks(p)
    tg, ta = p["gyro_gm_tau_s"], p["accel_gm_tau_s"]
    f = np.zeros((N_STATES, N_STATES))
    f[IX, IU] = 1.0
    f[IU, ITH] = -G
    f[IU, IAX] = 1.0
    f[IW, IAZ] = 1.0
    f[ITH, IBG] = 1.0
    f[IBG, IBG] = -1.0 / tg
    f[IAX, IAX] = -1.0 / ta
    f[IAZ, IAZ] = -1.0 / ta
    f[IY, IPSI] = speed_mps
    f[IPSI, IBGZ] = 1.0
    f[IBGZ, IBGZ] = -1.0 / tg
    q = np.zeros(N_STATES)
    q[IU] = q[IW] = vrw ** 2
    q[ITH] = q[IPSI] = arw ** 2
    q[IBG] = q[IBGZ] = 2.0 * p["gyro_gm_sigma"] ** 2 / tg
    q[IAX] = q[IAZ] = 2.0 * p["accel_gm_sigma"] ** 2 / ta
    return f, q


def discretize(f: np.ndarray, q: np.ndarray, dt: float):
    """Exact Phi = expm(F dt) and Qd = int Phi Q Phi^T (Van Loan)."""
    n = f.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -f
    m[:n, n:] = np.diag(q)
    m[n:, n:] = f.T
    e = linalg.expm(m * dt)
    phi = e[n:, n:].T
    qd = phi @ e[:n, n:]
    return phi, 0.5 * (qd + qd.T)


def scalar_update(pm: np.ndarray, h: np.ndarray, r: float) -> np.ndarray:
    """Covariance after one scalar measurement with row h and noise variance r (kept symmetric)."""
    ph = pm @ h
    pm = pm - np.outer(ph, ph) / (h @ ph + r)
    return 0.5 * (pm + pm.T)


def outage_sigmas(p: dict, speed_mps: float, times_s, nhc_sigma_mps: float | None = 0.01,
                  nhc_hz: float = 10.0) -> dict:
    """{t: (sigma_along_m, sigma_cross_m)} at the given times from an exact state at t = 0.
    nhc_sigma_mps None: no vertical constraint (gyro-only pitch)."""
    times = sorted(float(t) for t in times_s)
    if not times or times[0] <= 0:
        raise ValueError("nav_floor: times must be positive")
    dt = 1.0 / nhc_hz
    f, q = model(p, speed_mps)
    phi, qd = discretize(f, q, dt)
    h = np.zeros(N_STATES)
    h[IW], h[ITH] = 1.0, -speed_mps
    pm = np.zeros((N_STATES, N_STATES))
    out, k, t = {}, 0, 0.0
    for want in times:
        while t < want - 1e-9:
            step = min(dt, want - t)
            if step < dt - 1e-9:
                ph, qq = discretize(f, q, step)
                pm = ph @ pm @ ph.T + qq
            else:
                pm = phi @ pm @ phi.T + qd
                k += 1
                if nhc_sigma_mps is not None:
                    pm = scalar_update(pm, h, nhc_sigma_mps ** 2)
            t += step
        out[want] = (math.sqrt(max(pm[IX, IX], 0.0)), math.sqrt(max(pm[IY, IY], 0.0)))
    return out


def p_within(r: float, sigma_along: float, sigma_cross: float) -> float:
    """P(sqrt(x^2 + y^2) <= r) for independent zero-mean x ~ N(0, sa^2), y ~ N(0, sc^2)."""
    if r <= 0:
        return 0.0
    sa, sc = max(sigma_along, 1e-12), max(sigma_cross, 1e-12)
    if sa < sc:
        sa, sc = sc, sa

    def dens(x):
        half = math.sqrt(max(r * r - x * x, 0.0))
        return math.exp(-0.5 * (x / sa) ** 2) / (sa * math.sqrt(2 * math.pi)) * math.erf(half / (sc * math.sqrt(2)))

    val, _ = integrate.quad(dens, -r, r, limit=200, points=[0.0])
    return min(max(val, 0.0), 1.0)


def worst_of(sigmas, target_m: float) -> dict:
    """For independent tunnels with (sigma_along, sigma_cross) each: the probability that every one
    ends within target_m, and the median of the worst tunnel's error."""
    def cdf(r):
        return math.prod(p_within(r, a, c) for a, c in sigmas)

    hi = 10.0 * max(max(a, c) for a, c in sigmas) + 1e-6
    median = optimize.brentq(lambda r: cdf(r) - 0.5, 1e-9, hi, xtol=1e-4)
    return {"p_all_within_target": round(cdf(target_m), 4), "worst_median_m": round(median, 2)}


def receiver_floor(sigma_gm_m: float, tau_s: float, white_m: float, vel_sigma_mps: float,
                   rate_hz: float = 1.0) -> float:
    """Steady-state 1-sigma (one axis) of the position of a filter that models the receiver's
    Gauss-Markov error: fixes z = p + e + w (e Gauss-Markov sigma_gm_m / tau_s, w white white_m) and
    the motion known from a velocity with white error vel_sigma_mps at rate_hz. The receiver alone
    is sqrt(sigma_gm^2 + white^2); what the correlated part lets a filter gain is the difference."""
    dt = 1.0 / rate_hz
    a = math.exp(-dt / tau_s)
    phi = np.diag([1.0, a])
    q = np.diag([(vel_sigma_mps * dt) ** 2, sigma_gm_m ** 2 * (1.0 - a * a)])
    h = np.array([1.0, 1.0])
    p = np.diag([1e6, sigma_gm_m ** 2])
    for _ in range(100000):
        p = phi @ p @ phi.T + q
        k = p @ h / (h @ p @ h + white_m ** 2)
        p_new = p - np.outer(k, h @ p)
        if abs(p_new[0, 0] - p[0, 0]) < 1e-12 * max(p[0, 0], 1e-30):
            p = p_new
            break
        p = p_new
    return math.sqrt(p[0, 0])


# ------------------------------------------------------------------------------------------------
# The informed bound: the same optimal filter, but it has to learn the state at the tunnel entry
# from what a real filter has before it - the receiver's fixes and the vehicle's constraints.
#
# `outage_sigmas` above starts every tunnel with the exact state, so it bounds the drift only. Here
# the optimal filter runs the whole drive: from a vague start it takes the receiver's 1 Hz fixes
# (position per axis = truth + sigma(env) x(t) + white, x a unit Gauss-Markov process with the
# environment's correlation time, exactly tools/ibb/scenario/gnss_model.py; horizontal velocity
# with white error; no vertical velocity, NMEA has none), the exact vertical non-holonomic
# constraint while moving and exact zero-velocity / zero-rate updates while stopped, along the
# scenario's own speed profile (speed and along-track acceleration from LOG.truth.csv). Its error
# at the end of a tunnel window then holds both the entry error and the drift, which is what the
# bench measures. Error states (along-track x, u; height h and vertical velocity w, up; pitch th,
# y gyro bias bg, x/z accelerometer biases ax, az; the receiver's unit error states ex, eh, ey;
# cross-track y, heading psi, z gyro bias bgz):
#
#     x' = u    u' = -g th + ax + n_a    h' = w    w' = az + a th + n_a    th' = bg + n_g
#     y' = v psi    psi' = bgz + n_g    biases and receiver states first-order Gauss-Markov
#
# a the along-track acceleration (a pitch error puts it into the vertical channel). Left out: turns
# (a rotation about the vertical leaves a body-frame tilt and accelerometer bias as inseparable as
# before: both turn with the body), roll and the lateral accelerometer bias, the temperature drift,
# scale factors and misalignments (taken as known, as above). With these simplifications it is not
# a strict lower bound for a manoeuvring drive, but it is the best any filter can do with this
# information on this speed profile in the linear-Gaussian model.

IN = dict(x=0, u=1, h=2, w=3, th=4, bg=5, ax=6, az=7, ex=8, eh=9, ey=10, y=11, psi=12, bgz=13)
N_INFORMED = len(IN)
STOP_MPS = 0.05


def informed_model(p: dict, speed_mps: float, accel_mps2: float, tau_rx_s: float):
    """Continuous (F, diag Q) of the informed model at one instant."""
    vrw, arw = random_walks(p)
    tg, ta = p["gyro_gm_tau_s"], p["accel_gm_tau_s"]
    i = IN
    f = np.zeros((N_INFORMED, N_INFORMED))
    f[i["x"], i["u"]] = 1.0
    f[i["u"], i["th"]] = -G
    f[i["u"], i["ax"]] = 1.0
    f[i["h"], i["w"]] = 1.0
    f[i["w"], i["az"]] = 1.0
    f[i["w"], i["th"]] = accel_mps2
    f[i["th"], i["bg"]] = 1.0
    f[i["y"], i["psi"]] = speed_mps
    f[i["psi"], i["bgz"]] = 1.0
    for k, tau in (("bg", tg), ("bgz", tg), ("ax", ta), ("az", ta),
                   ("ex", tau_rx_s), ("eh", tau_rx_s), ("ey", tau_rx_s)):
        f[i[k], i[k]] = -1.0 / tau
    q = np.zeros(N_INFORMED)
    q[i["u"]] = q[i["w"]] = vrw ** 2
    q[i["th"]] = q[i["psi"]] = arw ** 2
    q[i["bg"]] = q[i["bgz"]] = 2.0 * p["gyro_gm_sigma"] ** 2 / tg
    q[i["ax"]] = q[i["az"]] = 2.0 * p["accel_gm_sigma"] ** 2 / ta
    q[i["ex"]] = q[i["eh"]] = q[i["ey"]] = 2.0 / tau_rx_s
    return f, q


def _update(pm: np.ndarray, row: dict, r: float) -> np.ndarray:
    """scalar_update with the row given as {state name: coefficient} of the informed model."""
    h = np.zeros(N_INFORMED)
    for k, c in row.items():
        h[IN[k]] = c
    return scalar_update(pm, h, r)


INFORMED_P0_SIGMA = {"x": 100.0, "y": 100.0, "h": 100.0, "u": 0.01, "w": 0.01,
                     "th": math.radians(1.0), "psi": math.radians(10.0), "ex": 1.0, "eh": 1.0, "ey": 1.0}


def informed_sigmas(p: dict, t_s, speed_mps, tunnels, windows_s, rx_env: dict | None = None,
                    nhc_sigma_mps: float = 0.01, rate_hz: float = 10.0, fix_hz: float = 1.0,
                    p0_sigma: dict | None = None) -> list:
    """For each tunnel (start_s, end_s) and each window D in windows_s with start + D <= end + 1:
    (start_s, D, sigma_along_m, sigma_cross_m) of the informed optimal filter D s after the tunnel
    starts (its error then: the entry error and the drift). t_s, speed_mps: the drive's speed profile
    (any rate; resampled at rate_hz). rx_env: {'open': ENV row, 'tunnel': ENV row} of
    tools/ibb/scenario/gnss_model.py (the default: that module's table). The drive starts stopped and
    unknown: INFORMED_P0_SIGMA (p0_sigma overrides entries), the biases at their Gauss-Markov sigma."""
    if rx_env is None:
        from .scenario.gnss_model import ENV, REACQ_S
        rx_env = {"open": ENV["open"], "tunnel": ENV["tunnel"], "reacq_s": REACQ_S}
    t_s, speed_mps = np.asarray(t_s, float), np.asarray(speed_mps, float)
    if t_s.size < 2 or np.any(np.diff(t_s) <= 0):
        raise ValueError("nav_floor: the speed profile needs increasing times")
    dt = 1.0 / rate_hz
    tt = np.arange(t_s[0], t_s[-1], dt)
    v = np.interp(tt, t_s, speed_mps)
    acc = np.gradient(v, dt)
    tunnels = sorted((float(a), float(b)) for a, b in tunnels)
    want = sorted((a + d, a, d) for a, b in tunnels for d in windows_s if a + d <= b + 1.0)
    i = IN
    _, arw = random_walks(p)
    pm = np.zeros((N_INFORMED, N_INFORMED))
    p0 = dict(INFORMED_P0_SIGMA, bg=p["gyro_gm_sigma"], bgz=p["gyro_gm_sigma"],
              ax=p["accel_gm_sigma"], az=p["accel_gm_sigma"])
    p0.update(p0_sigma or {})
    for k, s0 in p0.items():
        pm[i[k], i[k]] = s0 * s0
    op, tu = rx_env["open"], rx_env["tunnel"]
    reacq = rx_env.get("reacq_s", 2.0)
    sig = np.array([op["sig_h"], op["sig_v"]])
    a_s = math.exp(-1.0 / fix_hz / 3.0)        # the generator's 3 s smoothing of sigma(env)
    steps_per_fix = max(1, int(round(rate_hz / fix_hz)))
    out, wi, last_out = [], 0, -1e9
    cache = {}
    for k in range(tt.size):
        t = tt[k]
        in_tunnel = any(a <= t < b for a, b in tunnels)
        if in_tunnel:
            last_out = t
        env = tu if in_tunnel else op
        key = (round(float(v[k]), 3), round(float(acc[k]), 3), env["tau"])
        if key not in cache:
            f, q = informed_model(p, key[0], key[1], env["tau"])
            cache[key] = discretize(f, q, dt)
        phi, qd = cache[key]
        pm = phi @ pm @ phi.T + qd
        while wi < len(want) and want[wi][0] <= t + dt / 2:
            _, a, d = want[wi]
            out.append((a, d, math.sqrt(max(pm[i["x"], i["x"]], 0.0)), math.sqrt(max(pm[i["y"], i["y"]], 0.0))))
            wi += 1
        if v[k] < STOP_MPS:
            for kk in ("u", "w"):
                pm = _update(pm, {kk: 1.0}, nhc_sigma_mps ** 2)
            for kk in ("bg", "bgz"):     # zero rate: the gyro reads its bias (averaged over dt)
                pm = _update(pm, {kk: 1.0}, arw * arw / dt)
        else:
            pm = _update(pm, {"w": 1.0, "th": -v[k]}, nhc_sigma_mps ** 2)
        if k % steps_per_fix == 0:
            sig = a_s * sig + (1.0 - a_s) * np.array([env["sig_h"], env["sig_v"]])
            if not in_tunnel and t - last_out >= reacq:
                wh = op["white"]
                for pos, e, s in (("x", "ex", sig[0]), ("y", "ey", sig[0]), ("h", "eh", sig[1])):
                    pm = _update(pm, {pos: 1.0, e: s}, wh * wh)
                pm = _update(pm, {"u": 1.0}, op["vel"] ** 2)
                if v[k] >= STOP_MPS:
                    pm = _update(pm, {"psi": v[k]}, op["vel"] ** 2)
    return out
