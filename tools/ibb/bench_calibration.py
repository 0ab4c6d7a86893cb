"""Calibration bench (./tools/bench calibration): accuracy of the multi-position accelerometer
and magnetometer calibrations (firmware/calib: eq. 7 norm cost, Powell's dog leg) over many seeds.

For 12, 18 and 24 random orientations per seed, the averaged readings are simulated in Python
from known parameters (algorithms.md section 2 set-up: true scale factors +-3 %, misalignments
+-1 deg, biases +-60 mg, uniform; LSM303DLHC-class 2.2 mg per sample, each orientation averaged
over 2 s at 200 Hz) and solved twice on identical numbers: by the C solver through
`ibb-sim calibrate --poses - --gravity G --json`, and by scipy.optimize.least_squares ('lm', the
same residual) as the oracle. Figures: median / 95th percentile of the absolute parameter errors
(the three axes of every seed pooled), their RMS next to the Cramer-Rao bound (the inverse Fisher
information of the averaged readings at the true parameters), the solver's refusals (sets it
found unobservable) and the largest C-vs-oracle difference (relative, see rel_diff, and absolute
per parameter group). The magnetometer ("mag" key) runs the same comparison with the scenario
model's magnetometer errors (tools/ibb/scenario/imu_model.py: scale factors +-5 %, misalignments
+-3 deg, hard iron +-15 uT, uniform), 0.25 uT per sample averaged over 2 s at 200 Hz, the field
magnitude of the scenarios' site (52.5 uT) given to both solvers (`--ref`). A `static-cal`
scenario (tools/ibb-scenario, with temperature drift and bias instability) is calibrated end to
end by `ibb-sim calibrate LOG` and compared with its truth-sensor.json (accelerometer, gyro bias
and rotations, magnetometer with the field given and from the data).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

G0 = 9.80665
ARCMIN = math.pi / (180 * 60)
MG = G0 * 1e-3
# WGS-84 normal gravity at the scenarios' default site (45.4946 N, h -7 m): the bench's reference
LAT_DEG, H_M = 45.4946, -7.0


def normal_gravity(lat_rad, h):
    """WGS-84 Somigliana + TR8350.2 second-order height term (as firmware/calib/gravity.c)."""
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    ge, k, m = 9.7803253359, 0.00193185265241, 0.00344978650684
    s2 = math.sin(lat_rad) ** 2
    g0 = ge * (1 + k * s2) / math.sqrt(1 - e2 * s2)
    return g0 * (1 - 2 / a * (1 + f + m - 2 * f * s2) * h + 3 * h * h / (a * a))


def misalign(m):
    mx, my, mz = m
    return np.array([[1.0, -mz, my], [0.0, 1.0, -mx], [0.0, 0.0, 1.0]])


def apply_eq5(zeta, raw):
    """X = M SF^-1 (raw - B) for raw of shape (n, 3)."""
    sf, m, b = zeta[0:3], zeta[3:6], zeta[6:9]
    return ((raw - b) / sf) @ misalign(m).T


def forward_eq5(zeta, x):
    """The raw reading that eq. 5 maps exactly to x: raw = SF M^-1 x + B."""
    sf, m, b = zeta[0:3], zeta[3:6], zeta[6:9]
    return (x @ np.linalg.inv(misalign(m)).T) * sf + b


def residuals(zeta, raw, g):
    """Eq. 7 residuals ||f(raw, zeta)||^2 - g^2 (the C solver's)."""
    f = apply_eq5(zeta, raw)
    return np.sum(f * f, axis=1) - g * g


def jac_fd(fun, z, h=1e-7):
    r0 = fun(z)
    J = np.empty((r0.size, z.size))
    for j in range(z.size):
        zp = z.copy()
        zm = z.copy()
        zp[j] += h
        zm[j] -= h
        J[:, j] = (fun(zp) - fun(zm)) / (2 * h)
    return J


def crb(zeta, raw_true, g, sigma):
    """Cramer-Rao covariance of zeta: (J^T W J)^-1, W = 1 / var(r_k) with var(r_k) = sigma^2
    ||d r_k / d raw_k||^2 (independent noise sigma on every averaged axis)."""
    J = jac_fd(lambda z: residuals(z, raw_true, g), zeta)
    f = apply_eq5(zeta, raw_true)
    sf, m = zeta[0:3], zeta[3:6]
    # d r / d raw = 2 f^T M SF^-1
    D = 2 * (f @ misalign(m)) / sf
    var_r = sigma ** 2 * np.sum(D * D, axis=1)
    Jw = J / np.sqrt(var_r)[:, None]
    return np.linalg.inv(Jw.T @ Jw)


# the triads the bench draws: parameter spreads (uniform), reference magnitude, bias unit
KINDS = {
    "accel": {"scale": 0.03, "misalign_deg": 1.0, "bias": 60 * MG, "bias_unit": MG, "bias_name": "bias_mg"},
    "mag": {"scale": 0.05, "misalign_deg": 3.0, "bias": 15.0, "bias_unit": 1.0, "bias_name": "bias_ut"},
}
MAG_F_UT = 52.5  # tools/ibb/scenario/earth.py MONTREAL_MAG_F_UT


def draw_problem(rng, n, g, sigma, kind="accel"):
    k = KINDS[kind]
    sf = 1 + rng.uniform(-k["scale"], k["scale"], 3)
    m = np.radians(rng.uniform(-k["misalign_deg"], k["misalign_deg"], 3))
    b = rng.uniform(-k["bias"], k["bias"], 3)
    zeta = np.concatenate([sf, m, b])
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    raw_true = forward_eq5(zeta, -g * d)
    raw = raw_true + rng.normal(0, sigma, raw_true.shape)
    return zeta, raw_true, raw


def oracle(raw, g):
    from scipy.optimize import least_squares
    z0 = np.array([1, 1, 1, 0, 0, 0, 0, 0, 0], float)
    res = least_squares(residuals, z0, args=(raw, g), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        max_nfev=20000)
    return res.x


def c_solve(sim, raw, g, kind="accel"):
    text = "".join(f"{a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in raw)
    opt = "--gravity" if kind == "accel" else "--ref"
    r = subprocess.run([str(sim), "calibrate", "--poses", "-", opt, f"{g:.17g}", "--json"], input=text,
                       capture_output=True, text=True)
    if r.returncode not in (0, 1):
        raise RuntimeError(f"ibb-sim calibrate failed ({r.returncode}): {r.stderr.strip()}")
    out = json.loads(r.stdout)
    return out, np.array(out["accel"]["zeta"]) if out["ok"] else None


def rel_diff(c, o):
    """|c - o| / max(|o|, 1e-3) per parameter. Relative; the floor keeps parameters that happen to
    be near zero (a misalignment of 2e-6 rad, a bias of 2 mm/s^2) from turning a 5e-11 absolute
    difference, far below double-precision resolution of the flat cost there, into a large ratio:
    below 1e-3 (1 mrad, 0.1 mg) the figure is the absolute difference over 1e-3."""
    return np.abs(c - o) / np.maximum(np.abs(o), 1e-3)


def monte_carlo(sim, n, seeds, seed0=1, per_sample_mg=2.2, avg_s=2.0, rate_hz=200.0, kind="accel",
                per_sample_ut=0.25):
    """kind "accel": against normal gravity, per_sample_mg; "mag": against MAG_F_UT, per_sample_ut."""
    if kind == "accel":
        g = normal_gravity(math.radians(LAT_DEG), H_M)
        sigma = per_sample_mg * MG / math.sqrt(avg_s * rate_hz)
    else:
        g = MAG_F_UT
        sigma = per_sample_ut / math.sqrt(avg_s * rate_hz)
    bu = KINDS[kind]["bias_unit"]
    err_s, err_m, err_b, crb_s, crb_m, crb_b = [], [], [], [], [], []
    max_rel, refused, iters = 0.0, 0, []
    max_abs = np.zeros(3)  # scale ppm, misalignment arcmin, bias mg
    for k in range(seeds):
        rng = np.random.default_rng([seed0, n, k] + ([] if kind == "accel" else [1]))
        zeta, raw_true, raw = draw_problem(rng, n, g, sigma, kind)
        out, zc = c_solve(sim, raw, g, kind)
        if zc is None:
            refused += 1
            continue
        zo = oracle(raw, g)
        max_rel = max(max_rel, float(np.max(rel_diff(zc, zo))))
        d = np.abs(zc - zo)
        max_abs = np.maximum(max_abs, [d[0:3].max() / 1e-6, d[3:6].max() / ARCMIN, d[6:9].max() / bu])
        e = np.abs(zc - zeta)
        err_s += list(e[0:3] / 1e-6)
        err_m += list(e[3:6] / ARCMIN)
        err_b += list(e[6:9] / bu)
        C = np.diag(crb(zeta, raw_true, g, sigma))
        crb_s += list(C[0:3] / 1e-12)
        crb_m += list(C[3:6] / ARCMIN ** 2)
        crb_b += list(C[6:9] / bu ** 2)
        iters.append(out["accel"]["iterations"])

    def q(v, p):
        return round(float(np.percentile(v, p)), 4) if v else None

    def rms(v):
        return round(float(np.sqrt(np.mean(np.square(v)))), 4) if v else None

    bn = KINDS[kind]["bias_name"]
    return {
        "seeds": seeds,
        "solved": seeds - refused,
        "refused_unobservable": refused,
        "scale_ppm_median": q(err_s, 50), "scale_ppm_p95": q(err_s, 95),
        "misalign_arcmin_median": q(err_m, 50), "misalign_arcmin_p95": q(err_m, 95),
        f"{bn}_median": q(err_b, 50), f"{bn}_p95": q(err_b, 95),
        "scale_ppm_rms": rms(err_s), "crb_scale_ppm_rms": round(float(np.sqrt(np.mean(crb_s))), 4) if crb_s else None,
        "misalign_arcmin_rms": rms(err_m),
        "crb_misalign_arcmin_rms": round(float(np.sqrt(np.mean(crb_m))), 4) if crb_m else None,
        f"{bn}_rms": rms(err_b), f"crb_{bn}_rms": round(float(np.sqrt(np.mean(crb_b))), 4) if crb_b else None,
        "iterations_median": float(np.median(iters)) if iters else None,
        "oracle_max_rel_diff": max_rel,
        "oracle_max_abs_diff": {"scale_ppm": float(max_abs[0]), "misalign_arcmin": float(max_abs[1]),
                                bn: float(max_abs[2])},
    }


def mag_figures(out, truth):
    """Magnetometer parameters of one ibb-sim calibrate run against the truth (eq. 5 convention)."""
    mt = truth["sensors"]["mag"]["calibration_eq5"]
    fig = {"ok": out["mag_ok"], "poses": out["mag_poses"], "field_ut": round(out["mag"]["ref"], 4)}
    if out["mag_ok"]:
        z = np.array(out["mag"]["zeta"])
        e = np.abs(z - np.array(mt["SF"] + mt["M"] + mt["B"]))
        fig.update({"scale_ppm_max": round(float(np.max(e[0:3]) / 1e-6), 1),
                    "misalign_arcmin_max": round(float(np.max(e[3:6]) / ARCMIN), 3),
                    "bias_ut_max": round(float(np.max(e[6:9])), 4),
                    "norm_rms_before_ut": round(out["mag"]["rms_before"], 3),
                    "norm_rms_after_ut": round(out["mag"]["rms_after"], 4)})
    return fig


def run_calibrate(sim, log_path, *extra):
    truth = json.loads(Path(f"{log_path}.truth-sensor.json").read_text())
    st = truth["info"]["start"]
    r = subprocess.run([str(sim), "calibrate", str(log_path), "--lat", str(st["lat_deg"]), "--height", str(st["h_m"]),
                        "--json", *extra], capture_output=True, text=True)
    if r.returncode not in (0, 1):
        raise RuntimeError(f"ibb-sim calibrate {log_path} failed ({r.returncode}): {r.stderr.strip()}")
    return json.loads(r.stdout), truth


def scenario_figures(sim, log_path):
    """ibb-sim calibrate on a static-cal log vs the scenario's truth (eq. 5 convention)."""
    truth = json.loads(Path(f"{log_path}.truth-sensor.json").read_text())
    st = truth["info"]["start"]
    field = float(np.linalg.norm(truth["info"]["mag_ned_ut"]))
    out_f, _ = run_calibrate(sim, log_path, "--field", f"{field:.9g}")
    r = subprocess.run([str(sim), "calibrate", str(log_path), "--lat", str(st["lat_deg"]), "--height", str(st["h_m"]),
                        "--json"], capture_output=True, text=True)
    if r.returncode not in (0, 1):
        raise RuntimeError(f"ibb-sim calibrate {log_path} failed ({r.returncode}): {r.stderr.strip()}")
    out = json.loads(r.stdout)
    ce = truth["sensors"]["accel"]["calibration_eq5"]
    zt = np.array(ce["SF"] + ce["M"] + ce["B"])
    fig = {"poses": out["poses"], "missing": out["missing"], "ok": out["ok"]}
    if out["ok"]:
        z = np.array(out["accel"]["zeta"])
        e = np.abs(z - zt)
        fig.update({
            "scale_ppm_max": round(float(np.max(e[0:3]) / 1e-6), 1),
            "misalign_arcmin_max": round(float(np.max(e[3:6]) / ARCMIN), 3),
            "bias_mg_max": round(float(np.max(e[6:9]) / MG), 3),
            "norm_rms_before_mg": round(out["accel"]["rms_before"] / MG, 3),
            "norm_rms_after_mg": round(out["accel"]["rms_after"] / MG, 3),
        })
        gt = truth["sensors"]["gyro"]["calibration_eq5"]
        gb = np.array(gt["B"])
        fig["gyro_bias_err_dps_max"] = round(float(np.max(np.abs(np.array(out["gyro_bias_rads"]) - gb))) * 180 / math.pi, 5)
        gr = out["gyro_rot"]
        fig["gyro_rot_ok"] = gr["ok"]
        if gr["ok"]:
            fig["gyro_scale_ppm_max"] = round(float(np.max(np.abs(np.array(gr["sf"]) - np.array(gt["SF"])))) / 1e-6, 1)
            fig["gyro_misalign_arcmin_max"] = round(float(np.max(np.abs(np.array(gr["m"]) - np.array(gt["M"])))) / ARCMIN, 3)
            fig["gyro_rotations"] = gr["segments"]
            fig["gyro_direction_rms_mrad_before_after"] = [round(gr["rms_before_rad"] * 1e3, 3),
                                                           round(gr["rms_after_rad"] * 1e3, 3)]
    fig["mag_field_given"] = mag_figures(out_f, truth)
    # without the magnitude: M and B as with it; the SFs are the truth's over cbrt(SFx SFy SFz)
    fig["mag_field_from_data"] = mag_figures(out, truth)
    if out["mag_ok"]:
        sft = np.array(truth["sensors"]["mag"]["calibration_eq5"]["SF"])
        k = float(np.prod(sft)) ** (1 / 3)
        fig["mag_field_from_data"]["scale_ppm_max_vs_truth_over_k"] = round(
            float(np.max(np.abs(np.array(out["mag"]["zeta"][0:3]) - sft / k))) / 1e-6, 1)
        fig["mag_field_from_data"]["field_ut_vs_true_times_k"] = [round(out["mag"]["ref"], 4), round(field * k, 4)]
    return fig


def pywt_denoise(x, name, levels, mode):
    """The same VisuShrink recipe written with PyWavelets (the reference)."""
    import pywt
    c = pywt.wavedec(x, name, mode="periodization", level=levels)
    sigma = np.median(np.abs(c[-1])) / 0.6745
    thr = sigma * np.sqrt(2 * np.log(len(x)))
    c = [c[0]] + [pywt.threshold(d, thr, mode=mode) for d in c[1:]]
    return pywt.waverec(c, name, mode="periodization")


def c_denoise(sim, x, name, levels, mode):
    text = "".join(f"{v:.9g}\n" for v in x)
    r = subprocess.run([str(sim), "wavelet", "--wavelet", name, "--levels", str(levels), "--denoise", mode],
                       input=text, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"ibb-sim wavelet failed: {r.stderr.strip()}")
    return np.array([float(v) for v in r.stdout.split()])


def denoise_figures(sim, log_path, block=1024, levels=5):
    """De-noising RMSE on the scenario's own IMU noise: the accelerometer z and gyro x samples of
    the static-cal scenario's initial 30 s flat period (counts -> SI as the firmware does), cut in
    1024-sample blocks; each block's noise (block minus its mean) is added to a known smooth
    manoeuvre (0.3 Hz, 300 mg / 20 dps sine plus a step), de-noised by the C code and by pywt."""
    from ibb import log as ibblog, sensors
    data = ibblog.read_log(str(log_path))
    h = data.header
    acc = data.imu["accel"][:, 2].astype(float) * sensors.accel_mps2_per_count(h.accel_fs_g) / MG      # mg
    gyr = data.imu["gyro"][:, 0].astype(float) * sensors.gyro_rads_per_count(h.gyro_fs_dps) * 180 / math.pi
    n_static = int(28 * 200)  # inside the 30 s flat start (1 s stop + 30 s hold, minus margins)
    t = np.arange(block) / 200.0
    shape = np.sin(2 * np.pi * 0.3 * t) + 0.3 * np.tanh((t - 2.5) * 3)
    out = {"block": block, "levels": levels, "source": "static-cal initial flat period"}
    for chan, sig, amp, unit in (("accel_z", acc, 300.0, "mg"), ("gyro_x", gyr, 20.0, "dps")):
        blocks = [sig[200 + k * block: 200 + (k + 1) * block] for k in range((n_static - 200) // block)]
        noise = [b - b.mean() for b in blocks]
        fig = {"unit": unit, "blocks": len(blocks), "noise_rms": round(float(np.sqrt(np.mean(np.square(noise)))), 4)}
        for name in ("db4", "haar", "bior2.2"):
            for mode in ("hard", "soft"):
                rc, rp = [], []
                for nb in noise:
                    truth = amp * shape
                    x = np.asarray(truth + nb, dtype=np.float32).astype(float)
                    rc.append(np.sqrt(np.mean((c_denoise(sim, x, name, levels, mode) - truth) ** 2)))
                    rp.append(np.sqrt(np.mean((pywt_denoise(x, name, levels, mode) - truth) ** 2)))
                fig[f"{name}_{mode}_rmse_c"] = round(float(np.mean(rc)), 4)
                fig[f"{name}_{mode}_rmse_pywt"] = round(float(np.mean(rp)), 4)
        # the streaming de-noiser (db4, window 64, 3 levels, hard) over one long stretch: RMSE of
        # output(t) against truth(t - delay) for several delays
        x = np.asarray(np.concatenate([amp * shape + nb for nb in noise]), dtype=np.float32).astype(float)
        truth = np.concatenate([amp * shape] * len(noise))
        for d in (0, 8, 16, 32):
            text = "".join(f"{v:.9g}\n" for v in x)
            r = subprocess.run([str(sim), "wavelet", "--wavelet", "db4", "--levels", "3", "--denoise", "hard",
                                "--stream", "64", "--delay", str(d)], input=text, capture_output=True, text=True)
            y = np.array([float(v) for v in r.stdout.split()])
            fig[f"stream_db4_w64_delay{d}_rmse"] = round(float(np.sqrt(np.mean((y[64:] - truth[64 - d:len(truth) - d]) ** 2))), 4)
        out[chan] = fig
    # coefficient agreement with pywt.wavedec (periodization), levels 1-6, float32 input
    import pywt
    rng = np.random.default_rng(0)
    xw = np.asarray(rng.normal(0, 1, 1024), dtype=np.float32).astype(float)
    agree = {}
    for name in ("haar", "db2", "db4", "bior2.2"):
        worst = 0.0
        for lv in range(1, 7):
            r = subprocess.run([str(sim), "wavelet", "--wavelet", name, "--levels", str(lv)],
                               input="".join(f"{v:.9g}\n" for v in xw), capture_output=True, text=True)
            got = np.concatenate([np.array([float(v) for v in ln.split()]) for ln in r.stdout.strip().splitlines()])
            ref = np.concatenate(pywt.wavedec(xw, name, mode="periodization", level=lv))
            worst = max(worst, float(np.max(np.abs(got - ref)) / np.max(np.abs(xw))))
        agree[name] = worst
    out["coefficients_max_err_vs_pywt_rel_to_signal_max"] = agree
    return out


def suite(seed: int, quick: bool) -> dict:
    """Accelerometer calibration: C dog leg vs scipy oracle vs Cramer-Rao, 12/18/24 orientations."""
    from ibb import bench
    sim = bench.ensure_sim()
    seeds = 40 if quick else 300
    res = {"orientations": {}, "oracle_max_rel_diff": 0.0}
    for n in (12, 18, 24):
        bench.log(f"calibration: {n} orientations x {seeds} seeds")
        fig = monte_carlo(sim, n, seeds, seed0=seed)
        res["oracle_max_rel_diff"] = max(res["oracle_max_rel_diff"], fig.pop("oracle_max_rel_diff"))
        fig["oracle_max_abs_diff"] = fig.pop("oracle_max_abs_diff")
        res["orientations"][str(n)] = fig
    res["setup"] = {"per_sample_mg": 2.2, "averaged_s": 2.0, "rate_hz": 200, "true_scale_pct": 3,
                    "true_misalign_deg": 1, "true_bias_mg": 60, "orientations": "uniform random",
                    "gravity_mps2": normal_gravity(math.radians(LAT_DEG), H_M)}
    mag = {"orientations": {}, "oracle_max_rel_diff": 0.0}
    for n in (12, 18, 24):
        bench.log(f"calibration: magnetometer, {n} orientations x {seeds} seeds")
        fig = monte_carlo(sim, n, seeds, seed0=seed, kind="mag")
        mag["oracle_max_rel_diff"] = max(mag["oracle_max_rel_diff"], fig.pop("oracle_max_rel_diff"))
        fig["oracle_max_abs_diff"] = fig.pop("oracle_max_abs_diff")
        mag["orientations"][str(n)] = fig
    mag["setup"] = {"per_sample_ut": 0.25, "averaged_s": 2.0, "rate_hz": 200, "true_scale_pct": 5,
                    "true_misalign_deg": 3, "true_bias_ut": 15, "orientations": "uniform random",
                    "field_ut": MAG_F_UT}
    res["mag"] = mag
    lp = bench.scenario("static-cal", seed)
    res["static_cal_scenario"] = scenario_figures(sim, lp)
    res["denoise"] = denoise_figures(sim, lp)
    return res


if __name__ == "__main__":  # quick look without ./tools/bench
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    print(json.dumps(monte_carlo(Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])), indent=1))
