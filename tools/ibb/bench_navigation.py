"""Navigation benchmark (replaces the built-in `navigation` suite of tools/ibb/bench.py).

Fixed-seed scenarios, replayed through the firmware (host-release ibb-sim), scored against the
generator's truth:

* `ideal` (residential, open sky; 30 min, --quick 10 min): open-sky horizontal RMS of the filter
  against the receiver alone (its GGA fixes against the truth at the fix epoch).
* `harsh` (27.4 km: canyons with multipath jumps, three highway tunnels of 38-83 s, viaducts): the
  whole-drive figures and the maximum error in each tunnel.
* `outages` (built here as a scenario file): urban/highway driving in open sky with tunnels of
  10 s, 30 s and 60 s (three of each, some with a bend inside), replayed twice: with the header
  carrying the unit's true calibration (the paper's "rigorous initial calibration") and with
  the identity calibration (uncalibrated). outage_<D>s_max_m is the largest horizontal error over
  the first D seconds of every tunnel of nominal length D (the receiver comes back 2 s after the
  exit, so the last fix is 2 s older still); the _rms_ variant is the RMS over those tunnels of
  the per-tunnel maximum, the statistic KF-GINS reports.
* `outages` again, uncalibrated, with the IMU installed 0,2,3 deg (roll, pitch, yaw) off what the
  header says (ibb-scenario --mount-rpy 0,2,3 --header-mount-rpy 0,0,0): mount_error_outage_<D>s_*,
  to compare with uncalibrated_outage_<D>s_* (the navigator estimates the residual mounting).

Figures only, never pass/fail; docs/navigation.md quotes them with the command.
"""
from __future__ import annotations

import datetime as dt
import json
import math
import os
from pathlib import Path

import numpy as np

from . import bench
from . import eval as ibb_eval
from . import log as ibblog

OUTAGE_S = (10, 30, 60)
OUTAGE_REPEATS = 3
OUTAGE_TARGET_M = {10: 3.0, 30: 10.0, 60: 30.0}   # issue 5: worst tunnel of each length


def tunnel_kmh(rep: int, d: int) -> int:
    """Speed through the rep-th tunnel of nominal length d s (the scenario below)."""
    return (50, 80, 65)[(rep + d // 10) % 3]


def _outage_scenario() -> dict:
    segs = [{"type": "env", "env": "open"}, {"type": "stop", "duration_s": 30}]

    def block(kmh, turn):
        segs.extend([{"type": "accelerate", "to_kmh": kmh},
                     {"type": "cruise", "duration_s": 12},
                     {"type": "decelerate", "to_kmh": 20},
                     {"type": "turn", "angle_deg": turn, "radius_m": 15}])

    k = 0
    for rep in range(OUTAGE_REPEATS):
        for d in OUTAGE_S:
            kmh = tunnel_kmh(rep, d)
            # open sky before: streets with turns and a stop, so the filter has converged
            block(45, 90 if k % 2 else -90)
            segs.append({"type": "stop", "duration_s": 8})
            block(40, -90 if k % 2 else 90)
            segs.extend([{"type": "accelerate", "to_kmh": kmh}, {"type": "cruise", "duration_s": 15}])
            segs.append({"type": "env", "env": "tunnel"})
            if rep == 1:   # a bend inside the tunnel
                segs.extend([{"type": "cruise", "duration_s": 0.3 * d},
                             {"type": "turn", "angle_deg": 25 if k % 2 else -25, "radius_m": 300},
                             {"type": "cruise", "duration_s": 0.7 * d}])
            else:
                segs.append({"type": "cruise", "duration_s": d + 1})
            segs.append({"type": "env", "env": "open"})
            segs.append({"type": "cruise", "duration_s": 20})
            k += 1
    block(40, 90)
    segs.append({"type": "stop", "duration_s": 10})
    return {"name": "outages", "description": "open-sky driving with tunnels of 10, 30 and 60 s "
            "(tools/ibb/bench_navigation.py)", "segments": segs}


MOUNT_TRUE_RPY = "0,2,3"   # the unit as installed; the header says 0,0,0 (a hand-measured mount, wrong)


def _scenario_file(seed: int, mount_error: bool = False) -> Path:
    """Generate (or reuse) the outage scenario; returns the log path. mount_error: the IMU is
    installed at MOUNT_TRUE_RPY degrees but the header says identity."""
    bench.BENCH_DIR.mkdir(parents=True, exist_ok=True)
    doc = _outage_scenario()
    spec = bench.BENCH_DIR / "outages.json"
    text = json.dumps(doc, indent=1) + "\n"
    if not spec.exists() or spec.read_text() != text:
        spec.write_text(text)
    tag = f"outages-s{seed}" + ("-mount" if mount_error else "")
    path = bench.BENCH_DIR / f"{tag}.ibb"
    stamp = bench.BENCH_DIR / f"{tag}.stamp"
    import hashlib
    extra = ["--mount-rpy", MOUNT_TRUE_RPY, "--header-mount-rpy", "0,0,0"] if mount_error else []
    want = bench._generator_hash() + hashlib.sha256((text + " ".join(extra)).encode()).hexdigest()[:8]
    if path.exists() and stamp.exists() and stamp.read_text().strip() == want:
        return path
    bench.log(f"generating scenario {tag}")
    bench.run([bench.sys.executable, bench.TOOLS / "ibb-scenario", "--scenario-file", spec, "--out", path,
               "--seed", str(seed)] + extra, cwd=bench.ROOT)
    stamp.write_text(want + "\n")
    return path


def calibrated_copy(log_path: Path) -> Path:
    """The same log with the header carrying the unit's true calibration (LOG.truth-sensor.json,
    paper eq. 5 convention) instead of the identity."""
    out = log_path.with_name(log_path.stem + "-cal.ibb")
    src_stamp = f"{log_path.stat().st_mtime_ns}"
    stamp = out.with_suffix(".stamp")
    if out.exists() and stamp.exists() and stamp.read_text().strip() == src_stamp:
        return out
    sens = json.loads(Path(f"{log_path}.truth-sensor.json").read_text())["sensors"]
    d = ibblog.read_log(log_path)
    h = d.header

    def cal(tri):
        c = sens[tri]["calibration_eq5"]
        return tuple(float(x) for x in list(c["SF"]) + list(c["M"]) + list(c["B"]))

    h.cal_id = 1
    h.cal_accel = cal("accel")
    h.cal_gyro = cal("gyro")
    h.cal_mag = cal("mag")
    ibblog.write_log(out, h, imu=d.imu, uart=d.uart, notes=d.notes)
    for ext in (".truth.csv", ".events.csv", ".truth-sensor.json"):
        dst = Path(f"{out}{ext}")
        if dst.exists() or dst.is_symlink():
            dst.unlink()
        dst.symlink_to(Path(f"{log_path}{ext}").name)
    stamp.write_text(src_stamp + "\n")
    return out


def _utc_start(notes) -> dt.datetime:
    for n in notes:
        for part in n.split():
            if part.startswith("utc_start="):
                return dt.datetime.fromisoformat(part.split("=", 1)[1].replace("Z", "+00:00"))
    return dt.datetime(2024, 5, 14, 9, 0, 0, tzinfo=dt.timezone.utc)


def gnss_fixes(log_path: Path):
    """(t_s, lat_deg, lon_deg) of the receiver's valid GGA fixes, t in the scenario time base."""
    d = ibblog.read_log(log_path)
    t0 = _utc_start(d.notes)
    day0 = t0.replace(hour=0, minute=0, second=0, microsecond=0)
    base = (t0 - day0).total_seconds()
    out = []
    buf = b"".join(c for _, c in d.uart)
    for line in buf.split(b"\n"):
        if not line.startswith(b"$GPGGA") and not line.startswith(b"$GNGGA"):
            continue
        f = line.split(b"*")[0].decode("ascii", "replace").split(",")
        if len(f) < 7 or not f[2] or not f[6] or f[6] == "0" or not f[1]:
            continue
        tod = int(f[1][0:2]) * 3600 + int(f[1][2:4]) * 60 + float(f[1][4:])
        t = tod - base
        while t < -1.0:
            t += 86400.0
        lat = int(f[2][:2]) + float(f[2][2:]) / 60.0
        lat = -lat if f[3] == "S" else lat
        lon = int(f[4][:3]) + float(f[4][3:]) / 60.0
        lon = -lon if f[5] == "W" else lon
        out.append((t, lat, lon))
    return np.array(out, dtype=float).reshape(-1, 3)


def _env(truth_events, t_end):
    return {k: ibb_eval.intervals(truth_events, k + "_start", k + "_end", t_end) for k in ibb_eval.ENV_KINDS}


def _rms(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return round(float(np.sqrt(np.mean(x * x))), 3) if x.size else None


def _p95(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return round(float(np.percentile(x, 95)), 3) if x.size else None


def score(log_path: Path, run_dir: Path) -> dict:
    """Filter and receiver errors of one replay, split by environment."""
    track = ibb_eval.load_track(str(run_dir / "track.csv"))
    truth = ibb_eval.load_truth(f"{log_path}.truth.csv")
    tev = ibb_eval.load_truth_events(f"{log_path}.events.csv")
    errs = ibb_eval.nav_errors(track, truth)
    t = track["t_s"]
    env = _env(tev, float(max(t[-1], truth["t_s"][-1])))
    ok = errs["compared"]
    in_any = ibb_eval._in_intervals(t, [iv for k in ibb_eval.ENV_KINDS for iv in env[k]])
    in_canyon = ibb_eval._in_intervals(t, env["canyon"])
    he = errs["horizontal_m"]
    res = {"horizontal_rms_m": _rms(he[ok]), "horizontal_p95_m": _p95(he[ok]),
           "open_sky_rms_m": _rms(he[ok & ~in_any]), "open_sky_p95_m": _p95(he[ok & ~in_any])}
    if env["canyon"]:
        res["canyon_rms_m"] = _rms(he[ok & in_canyon])
        res["canyon_p95_m"] = _p95(he[ok & in_canyon])
    # the receiver alone, at its fix epochs
    fx = gnss_fixes(log_path)
    if fx.size:
        tr = ibb_eval.interp_truth(truth, fx[:, 0])
        inside = tr["inside"]
        e, n = ibb_eval.enu_offset(np.where(inside, fx[:, 1], 0.0), np.where(inside, fx[:, 2], 0.0),
                                   np.where(inside, tr["lat_deg"], 0.0), np.where(inside, tr["lon_deg"], 0.0),
                                   np.where(inside, tr["h_m"], 0.0))
        ge = np.where(inside, np.hypot(e, n), np.nan)
        g_any = ibb_eval._in_intervals(fx[:, 0], [iv for k in ibb_eval.ENV_KINDS for iv in env[k]])
        res["_fix_t"], res["_fix_err"] = fx[:, 0], ge
        res["gnss_only_rms_m"] = _rms(ge[~g_any])
        res["gnss_only_p95_m"] = _p95(ge[~g_any])
        if env["canyon"]:
            gc = ibb_eval._in_intervals(fx[:, 0], env["canyon"])
            res["gnss_only_canyon_rms_m"] = _rms(ge[gc])
            res["gnss_only_canyon_p95_m"] = _p95(ge[gc])
    outs = []
    for kind in ibb_eval.OUTAGE_KINDS:
        for a, b, closed in env[kind]:
            outs.append((a, b))
    res["_outages"] = []
    east, north = errs["east_m"], errs["north_m"]
    for a, b in sorted(outs):
        m = ok & (t >= a) & (t <= b)
        o = {"start_t_s": a, "duration_s": b - a, "t": t[m] - a, "err": he[m], "sig": track["sigma_h_m"][m]}
        if m.any():
            # drift: how far the error moved from its value at the entry (what the INS added)
            en = np.stack([east[m], north[m]], axis=1)
            o["entry_err_m"] = float(he[m][0])
            o["drift_m"] = np.hypot(*(en - en[0]).T)
        if "_fix_t" in res:
            before = (res["_fix_t"] <= a) & np.isfinite(res["_fix_err"])
            if before.any():
                o["receiver_entry_err_m"] = float(res["_fix_err"][before][-1])
        res["_outages"].append(o)
    sig = track["sigma_h_m"]
    mc = ok & np.isfinite(sig) & (sig > 0)
    if mc.any():
        res["within_2sigma_fraction"] = round(float(np.mean(he[mc] <= 2.0 * sig[mc])), 3)
    return res


def _outage_figures(outs, prefix=""):
    """Each tunnel counts for the longest nominal duration it covers (a bend makes it longer)."""
    fig = {}
    per = {d: [] for d in OUTAGE_S}
    drift = {d: [] for d in OUTAGE_S}    # max over the window of |error - error at the entry|
    entry = {d: [] for d in OUTAGE_S}    # the filter's error at the entry
    recv = {d: [] for d in OUTAGE_S}     # the receiver's error at its last fix before the entry
    for o in outs:
        cover = [d for d in OUTAGE_S if d <= o["duration_s"] + 0.5]
        if not cover:
            continue
        d = max(cover)
        m = o["t"] <= d
        if m.any():
            per[d].append(float(np.nanmax(o["err"][m])))
            if "drift_m" in o:
                drift[d].append(float(np.nanmax(o["drift_m"][m])))
                entry[d].append(o["entry_err_m"])
            if "receiver_entry_err_m" in o:
                recv[d].append(o["receiver_entry_err_m"])
    for d in OUTAGE_S:
        if per[d]:
            fig[f"{prefix}outage_{d}s_max_m"] = round(max(per[d]), 3)
            fig[f"{prefix}outage_{d}s_rms_m"] = _rms(per[d])
            fig[f"{prefix}outage_{d}s_n"] = len(per[d])
            fig[f"{prefix}outage_{d}s_per_tunnel_max_m"] = [round(x, 2) for x in per[d]]
        if drift[d]:
            fig[f"{prefix}outage_{d}s_drift_max_m"] = round(max(drift[d]), 3)
            fig[f"{prefix}outage_{d}s_drift_rms_m"] = _rms(drift[d])
            fig[f"{prefix}outage_{d}s_entry_max_m"] = round(max(entry[d]), 3)
        if recv[d]:
            fig[f"{prefix}outage_{d}s_receiver_entry_max_m"] = round(max(recv[d]), 3)
    return fig


def replay(log_path: Path, out_dir: Path) -> None:
    """bench.replay, or the binary named by IBB_SIM (as tools/tests/test_sim_cli.py honours it)."""
    sim = os.environ.get("IBB_SIM")
    if not sim:
        bench.replay(log_path, out_dir)
        return
    bench.run([sim, "replay", log_path, "--out", out_dir, "--quiet", "--no-progress"], cwd=bench.ROOT)


def suite(seed: int, quick: bool) -> dict:
    """GNSS/INS EKF accuracy: open sky vs receiver, harsh drive, 10/30/60 s outages (cal/uncal)."""
    fig = {"seed": seed, "quick": quick}
    # 1. open sky (ideal)
    lp = bench.scenario("ideal", seed, 10 if quick else 30)
    od = bench.BENCH_DIR / f"nav-ideal-{seed}"
    replay(lp, od)
    s = score(lp, od)
    fig["open_sky_rms_m"] = s["open_sky_rms_m"]
    fig["open_sky_p95_m"] = s["open_sky_p95_m"]
    fig["gnss_only_rms_m"] = s.get("gnss_only_rms_m")
    fig["gnss_only_p95_m"] = s.get("gnss_only_p95_m")
    fig["ideal_within_2sigma_fraction"] = s.get("within_2sigma_fraction")
    # 2. harsh (the whole 27.4 km: generation and replay take seconds)
    try:
        lp = bench.scenario("harsh", seed)
    except bench.BenchError as e:   # the generator refuses some seeds (route longer than 27.4 km)
        fig["harsh_error"] = str(e)[-160:]
        lp = None
    if lp is not None:
        _harsh(fig, lp, seed)
    # 3. outages, calibrated and not
    lp = _scenario_file(seed)
    for prefix, path in (("", calibrated_copy(lp)), ("uncalibrated_", lp)):
        od = bench.BENCH_DIR / f"nav-outages-{prefix or 'calibrated_'}{seed}"
        replay(path, od)
        s = score(path, od)
        fig.update(_outage_figures(s["_outages"], prefix))
        fig[f"{prefix}outages_open_sky_rms_m"] = s["open_sky_rms_m"]
    # 4. the same drive, uncalibrated, with the IMU installed 0,2,3 deg off what the header says: the
    # navigator estimates the residual mounting (docs/navigation.md); compare with uncalibrated_
    lp = _scenario_file(seed, mount_error=True)
    od = bench.BENCH_DIR / f"nav-outages-mount-{seed}"
    replay(lp, od)
    s = score(lp, od)
    fig.update(_outage_figures(s["_outages"], "mount_error_"))
    fig["mount_error_outages_open_sky_rms_m"] = s["open_sky_rms_m"]
    fig["kf_gins_consumer_rms_of_max_m"] = {"10s": 4.8, "30s": 22.1, "60s": 88.9}
    fig.update(floor_figures(Path(f"{_scenario_file(seed)}.truth-sensor.json")))
    fig.update(informed_figures(_scenario_file(seed)))
    return fig


def floor_figures(truth_sensor, seeds: int = 1) -> dict:
    """tools/ibb/nav_floor.py for this bench's tunnels (speeds from tunnel_kmh), as flat keys: per
    length D the 1-sigma along/cross-track error after D s of an optimal filter that knows the exact
    state at the entry (floor_outage_<D>s_sigma_along_m, one per tunnel speed), and over the tunnels
    of that length (this seed's, and 4 seeds' as pooled in docs/navigation.md) the probability that
    even it keeps the worst tunnel within the target (_p_within_target) and the median of its worst
    tunnel (_worst_median_m)."""
    from . import nav_floor
    p = nav_floor.params_from_truth_sensor(truth_sensor)
    out = {"floor_model": "tools/ibb/nav_floor.py: exact state at the entry, exact vertical NHC "
                          "(0.01 m/s, 10 Hz), straight level road, the scenario's noise and Gauss-Markov biases"}
    for d in OUTAGE_S:
        sig = [nav_floor.outage_sigmas(p, tunnel_kmh(rep, d) / 3.6, [d])[float(d)]
               for rep in range(OUTAGE_REPEATS)]
        k = f"floor_outage_{d}s"
        out[f"{k}_speeds_kmh"] = [tunnel_kmh(r, d) for r in range(OUTAGE_REPEATS)]
        out[f"{k}_sigma_along_m"] = [round(a, 2) for a, _ in sig]
        out[f"{k}_sigma_cross_m"] = [round(c, 2) for _, c in sig]
        for tag, n in (("", seeds), ("_pooled4", 4 * seeds)):
            w = nav_floor.worst_of(sig * n, OUTAGE_TARGET_M[d])
            out[f"{k}{tag}_p_within_target"] = w["p_all_within_target"]
            out[f"{k}{tag}_worst_median_m"] = w["worst_median_m"]
    # what the 60 s bound depends on: the accelerometer's bias instability (an assumption of the
    # scenario generator) and how tight the vertical constraint can be
    for tag, over, nhc in (("accel_gm_0.25mg", {"accel_gm_sigma": 0.25e-3 * nav_floor.G}, 0.01),
                           ("accel_gm_0.1mg", {"accel_gm_sigma": 0.1e-3 * nav_floor.G}, 0.01),
                           ("nhc_0.5mps", {}, 0.5)):
        q = dict(p, **over)
        sig = [nav_floor.outage_sigmas(q, tunnel_kmh(rep, 60) / 3.6, [60], nhc_sigma_mps=nhc)[60.0]
               for rep in range(OUTAGE_REPEATS)]
        w = nav_floor.worst_of(sig * 4 * seeds, OUTAGE_TARGET_M[60])
        out[f"floor_outage_60s_pooled4_worst_median_m_{tag}"] = w["worst_median_m"]
        out[f"floor_outage_60s_pooled4_p_within_target_{tag}"] = w["p_all_within_target"]
    # the receiver: open sky in the scenarios (tools/ibb/scenario/gnss_model.py) against a filter that
    # models its Gauss-Markov error with the velocity at 0.05 m/s
    out["floor_receiver_alone_sigma_axis_m"] = round(math.hypot(1.6, 0.35), 3)
    out["floor_receiver_modelled_sigma_axis_m"] = round(nav_floor.receiver_floor(1.6, 120.0, 0.35, 0.05), 3)
    return out


def _nominal_length(d_s: float) -> int:
    """The outage length D a tunnel of d_s seconds counts for (0: shorter than every D)."""
    return max([d for d in OUTAGE_S if d <= d_s + 0.5] or [0])


def informed_figures(log_path: Path, seeds: int = 1) -> dict:
    """tools/ibb/nav_floor.py's informed bound on this log's drive (its speed profile and tunnels from
    LOG.truth.csv / LOG.events.csv, its unit from LOG.truth-sensor.json): per length D the 1-sigma
    along/cross-track error D s into each tunnel of that length (entry error and drift) of an
    optimal filter that learnt the entry state from the receiver's fixes and the constraints
    (bound_informed_outage_<D>s_sigma_along_m / _sigma_cross_m, _rms_m to set beside the measured
    outage_<D>s_rms_m), and over the tunnels of that length (this log's, and 4 logs' as pooled in
    docs/navigation.md) the probability that it keeps the worst tunnel within the target and the
    median of its worst tunnel; the pooled figures again with the accelerometer's bias instability
    at 0.25 and 0.1 mg (an assumption of the scenario generator)."""
    from . import nav_floor
    truth = ibb_eval.load_truth(f"{log_path}.truth.csv")
    tev = ibb_eval.load_truth_events(f"{log_path}.events.csv")
    tunnels = [(a, b) for a, b, _ in _env(tev, float(truth["t_s"][-1]))["tunnel"]]
    speed = np.hypot(truth["vn_mps"], truth["ve_mps"])
    p = nav_floor.params_from_truth_sensor(f"{log_path}.truth-sensor.json")
    length = {a: _nominal_length(b - a) for a, b in tunnels}
    out = {"bound_informed_model": "tools/ibb/nav_floor.py informed_sigmas: the entry state learnt from "
                                   "the receiver's fixes (its Gauss-Markov error model) and exact constraints "
                                   "along this drive's speed profile; the scenario's noise and Gauss-Markov biases"}
    for tag, over in (("", {}), ("_accel_gm_0.25mg", {"accel_gm_sigma": 0.25e-3 * nav_floor.G}),
                      ("_accel_gm_0.1mg", {"accel_gm_sigma": 0.1e-3 * nav_floor.G})):
        res = nav_floor.informed_sigmas(dict(p, **over), truth["t_s"], speed, tunnels, OUTAGE_S)
        for d in OUTAGE_S:
            sig = [(sa, sc) for a, dd, sa, sc in res if dd == d and length[a] == d]
            if not sig:
                continue
            k = f"bound_informed_outage_{d}s"
            if not tag:
                out[f"{k}_sigma_along_m"] = [round(a, 2) for a, _ in sig]
                out[f"{k}_sigma_cross_m"] = [round(c, 2) for _, c in sig]
                out[f"{k}_rms_m"] = round(math.sqrt(sum(a * a + c * c for a, c in sig) / len(sig)), 2)
            for pool, n in (("", seeds), ("_pooled4", 4 * seeds)):
                if tag and not pool:
                    continue
                w = nav_floor.worst_of(sig * n, OUTAGE_TARGET_M[d])
                out[f"{k}{pool}_p_within_target{tag}"] = w["p_all_within_target"]
                out[f"{k}{pool}_worst_median_m{tag}"] = w["worst_median_m"]
    return out


def _harsh(fig, lp, seed):
    od = bench.BENCH_DIR / f"nav-harsh-{seed}"
    replay(lp, od)
    s = score(lp, od)
    for k in ("horizontal_rms_m", "horizontal_p95_m", "open_sky_rms_m", "canyon_rms_m", "canyon_p95_m",
              "gnss_only_rms_m", "gnss_only_canyon_rms_m", "gnss_only_canyon_p95_m", "within_2sigma_fraction"):
        if k in s:
            fig[f"harsh_{k}"] = s[k]
    for i, o in enumerate(s["_outages"], 1):
        fig[f"harsh_tunnel{i}_s"] = round(o["duration_s"], 1)
        fig[f"harsh_tunnel{i}_max_m"] = round(float(np.nanmax(o["err"])), 3) if o["err"].size else None
