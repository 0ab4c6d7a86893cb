"""Collision bench (replaces the built-in `collision` suite): both detector modes on scenarios with truth.

Scenarios (fixed seed): `crash-suite` (12 collisions, 3 in a tunnel), `collision-bench`
(tools/ibb/scenarios/collision-bench.json: 40 collisions, 5-40 km/h from 8 directions, 50-150 ms, at
3.5-30 m/s, 4 in tunnels 10 s / 30 s after the entrance), `ideal` (paper 4.3.1: 3.5 h, 20 low-speed
collisions; 30 min with --quick) and the nuisance set: `nuisance` and
tools/ibb/scenarios/nuisance-long.json (harsh braking, cornering, lane changes, potholes, speed
bumps, door slams, knocks on the unit; no collision).

Figures per mode (`paper`, `delta_v`):
  detect_rate_ge8 / detect_rate_5_8   detected / truth collisions with delta-V >= 8 / in [5, 8) km/h
  false_triggers, nuisance_hours      unmatched detections in the nuisance set (nuisance,
                                      nuisance-long, and the driving of `ideal`) and its duration
  false_triggers_collision_scenarios  unmatched detections in crash-suite and collision-bench
  latency_ms_max                      trigger time minus the time the TRUE horizontal delta-V of the
                                      pulse crossed the mode's trigger threshold (events.json
                                      trigger_kmh; 4.5 km/h by default), over detected collisions
                                      whose truth delta-V reaches it. For `paper` (no delta-V
                                      threshold) it is measured from the pulse start.
  pos_err_open_m_max                  accident position error at time zero, collisions outside tunnels
                                      (pos_err_open_gnss_m_max: of those, the navigator in GNSS state)
  pos_err_tunnel_m_max                collisions up to 40 s inside a tunnel (the issue's "after 10/30 s
                                      in a tunnel"; pos_err_tunnel_any_m_max: at any depth), with
                                      pos_err_tunnel_10s_m_max / _30s_ for those 5-20 s / 20-40 s in
A detection matches a truth collision within 1 s (tools/ibb/eval.py).

IBB_BENCH_SIM=PATH runs a prebuilt ibb-sim instead of building the host-release preset.
"""
from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from ibb import bench
from ibb import eval as E

SCEN_DIR = Path(__file__).resolve().parent / "scenarios"
MODES = ("paper", "delta_v")


def _sim() -> Path:
    p = os.environ.get("IBB_BENCH_SIM")
    if p:
        return Path(p)
    return bench.ensure_sim()


def _scenario_file(name: str, seed: int) -> Path:
    """Generate (or reuse) a scenario from tools/ibb/scenarios/NAME.json."""
    src = SCEN_DIR / f"{name}.json"
    bench.BENCH_DIR.mkdir(parents=True, exist_ok=True)
    tag = f"{name}-s{seed}"
    path = bench.BENCH_DIR / f"{tag}.ibb"
    stamp = bench.BENCH_DIR / f"{tag}.stamp"
    want = bench._generator_hash() + hashlib.sha256(src.read_bytes()).hexdigest()[:16]
    if path.exists() and stamp.exists() and stamp.read_text().strip() == want:
        return path
    bench.log(f"generating scenario {tag}")
    t0 = time.monotonic()
    bench.run([sys.executable, bench.TOOLS / "ibb-scenario", "--scenario-file", src, "--out", path,
               "--seed", str(seed)], cwd=bench.ROOT)
    bench.log(f"generated {tag} in {time.monotonic() - t0:.1f} s")
    stamp.write_text(want + "\n")
    return path


def _replay(sim: Path, log_path: Path, out_dir: Path, mode: str) -> None:
    bench.run([sim, "replay", log_path, "--out", out_dir, "--quiet", "--no-progress", "--detector", mode],
              cwd=bench.ROOT)


def _crossing_time(truth, t_start: float, dur_s: float, thr_kmh: float):
    """First time after t_start at which |v_h(t) - v_h(t_start)| reaches thr_kmh (truth, 200 Hz,
    linear interpolation between rows); None if it never does within the pulse + 50 ms."""
    t = truth["t_s"]
    i0 = int(np.searchsorted(t, t_start))
    i1 = int(np.searchsorted(t, t_start + dur_s + 0.05)) + 1
    if i0 <= 0 or i1 >= len(t):
        return None
    vn0 = np.interp(t_start, t, truth["vn_mps"])
    ve0 = np.interp(t_start, t, truth["ve_mps"])
    seg = slice(i0, i1)
    dv = np.hypot(truth["vn_mps"][seg] - vn0, truth["ve_mps"][seg] - ve0) * 3.6
    k = np.nonzero(dv >= thr_kmh)[0]
    if len(k) == 0:
        return None
    j = i0 + int(k[0])
    prev_dv = dv[k[0] - 1] if k[0] > 0 else 0.0
    prev_t = t[j - 1] if k[0] > 0 else t_start
    frac = (thr_kmh - prev_dv) / (dv[k[0]] - prev_dv) if dv[k[0]] > prev_dv else 1.0
    return float(prev_t + frac * (t[j] - prev_t))


def _tunnel_intervals(truth_events, t_end):
    return E.intervals(truth_events, "tunnel_start", "tunnel_end", t_end)


def _score(log_path: Path, out_dir: Path, mode: str, acc: dict, role: str) -> None:
    truth = E.load_truth(f"{log_path}.truth.csv")
    truth_events = E.load_truth_events(f"{log_path}.events.csv")
    events = E.load_events(str(out_dir / "events.json"))
    det = E.evaluate_detection(events, truth_events, truth, 1.0)
    collisions = [e for e in truth_events if e["kind"] == "collision"]
    tunnels = _tunnel_intervals(truth_events, float(truth["t_s"][-1]))
    by_t = {c["t_s"]: c for c in collisions}
    ev_by_t = {float(e["t_s"]): e for e in events}
    for c in collisions:
        band = "ge8" if c["delta_v_kmh"] >= 8.0 else ("5_8" if c["delta_v_kmh"] >= 5.0 else "lt5")
        acc["truth_" + band] += 1
    for m in det["matches"]:
        c = by_t[m["truth_t_s"]]
        band = "ge8" if c["delta_v_kmh"] >= 8.0 else ("5_8" if c["delta_v_kmh"] >= 5.0 else "lt5")
        acc["hit_" + band] += 1
        ev = ev_by_t.get(m["t_s"], {})
        trig = ev.get("trigger_t_s")
        thr = ev.get("trigger_kmh")
        if trig is not None:
            if thr is not None and mode != "paper":
                tc = _crossing_time(truth, c["t_s"], (c["duration_ms"] or 100.0) * 1e-3, float(thr))
                if tc is not None:
                    acc["latency_ms"].append((trig - tc) * 1e3)
            else:
                acc["latency_ms"].append((trig - c["t_s"]) * 1e3)
        err = m["position_error_m"]
        if err is not None:
            inside = [iv for iv in tunnels if iv[0] <= c["t_s"] <= iv[1]]
            if inside:
                since = c["t_s"] - inside[0][0]
                acc["pos_tunnel_any"].append(err)
                if since < 40.0:
                    acc["pos_tunnel"].append(err)  # the "after 10/30 s in a tunnel" cases
                if 5.0 <= since < 20.0:
                    acc["pos_tunnel_10"].append(err)
                elif 20.0 <= since < 40.0:
                    acc["pos_tunnel_30"].append(err)
            else:
                acc["pos_open"].append(err)
                if m["nav_state"] == "GNSS":
                    acc["pos_open_gnss"].append(err)
        if m["delta_v_error_kmh"] is not None:
            acc["dv_err"].append(m["delta_v_error_kmh"])
    if role == "nuisance":
        acc["false_triggers"] += det["false_alarms"]
        acc["nuisance_hours"] += det["drive_hours"]
    else:
        acc["false_triggers_collision"] += det["false_alarms"]


def _rate(hit, n):
    return round(hit / n, 4) if n else None


def _max(v, nd=1):
    return round(max(v), nd) if v else None


def suite(seed: int, quick: bool) -> dict:
    """Collision detection of both modes (paper, delta_v): rates per delta-V band, false triggers,
    latency, accident position error."""
    sim = _sim()
    logs = [
        (bench.scenario("crash-suite", seed), "collision"),
        (_scenario_file("collision-bench", seed), "collision"),
        (bench.scenario("ideal", seed, 30 if quick else None), "nuisance"),
        (bench.scenario("nuisance", seed), "nuisance"),
        (_scenario_file("nuisance-long", seed), "nuisance"),
    ]
    out = {}
    for mode in MODES:
        acc = {k: 0 for k in ("truth_ge8", "truth_5_8", "truth_lt5", "hit_ge8", "hit_5_8", "hit_lt5",
                              "false_triggers", "false_triggers_collision")}
        acc["nuisance_hours"] = 0.0
        for k in ("latency_ms", "pos_open", "pos_open_gnss", "pos_tunnel", "pos_tunnel_any", "pos_tunnel_10",
                  "pos_tunnel_30", "dv_err"):
            acc[k] = []
        for lp, role in logs:
            od = bench.BENCH_DIR / f"col-{lp.stem}-{mode}"
            _replay(sim, lp, od, mode)
            _score(lp, od, mode, acc, role)
        dv = acc["dv_err"]
        out[mode] = {
            "seed": seed, "quick": quick,
            "detect_rate_ge8": _rate(acc["hit_ge8"], acc["truth_ge8"]),
            "detect_rate_5_8": _rate(acc["hit_5_8"], acc["truth_5_8"]),
            "detected_ge8": acc["hit_ge8"], "truth_ge8": acc["truth_ge8"],
            "detected_5_8": acc["hit_5_8"], "truth_5_8": acc["truth_5_8"],
            "detected_lt5": acc["hit_lt5"], "truth_lt5": acc["truth_lt5"],
            "false_triggers": acc["false_triggers"],
            "nuisance_hours": round(acc["nuisance_hours"], 3),
            "false_triggers_per_hour": round(acc["false_triggers"] / acc["nuisance_hours"], 3)
            if acc["nuisance_hours"] > 0 else None,
            "false_triggers_collision_scenarios": acc["false_triggers_collision"],
            "latency_ms_max": _max(acc["latency_ms"]),
            "latency_ms_min": round(min(acc["latency_ms"]), 1) if acc["latency_ms"] else None,
            "latency_reference": "pulse start" if mode == "paper" else "true delta-V crossing the trigger_kmh",
            "pos_err_open_m_max": _max(acc["pos_open"], 2),
            "pos_err_open_gnss_m_max": _max(acc["pos_open_gnss"], 2),
            "pos_err_tunnel_m_max": _max(acc["pos_tunnel"], 2),
            "pos_err_tunnel_any_m_max": _max(acc["pos_tunnel_any"], 2),
            "pos_err_tunnel_10s_m_max": _max(acc["pos_tunnel_10"], 2),
            "pos_err_tunnel_30s_m_max": _max(acc["pos_tunnel_30"], 2),
            "delta_v_error_kmh_rms": round(math.sqrt(sum(x * x for x in dv) / len(dv)), 2) if dv else None,
        }
    return out
