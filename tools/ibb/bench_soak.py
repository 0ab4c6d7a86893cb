"""Soak benchmark (`./tools/bench soak`): >= 24 h of simulated driving replayed in one piece through
the host-release ibb-sim, then checked: no NaN, no impossible position, no health failure, no
drift of the clock handling, and as many events (and stored records) as the truth has collisions.

The drive is built from `ideal` (paper 4.3.1: residential driving, open sky, low-speed collisions)
chunks of CHUNK_MIN minutes, each with its own route (route seed = (seed, k)) but one sensor set and
one receiver error process (the `--seed` of ibb-scenario for everything else), and each starting
where and as the previous one ended (truth position, height, heading; the receiver keeps its fix:
no time-to-first-fix at a join). tools/ibb/logcat.py joins them with a continuous clock, sequence
numbers and UTC. What still changes at a join (stated in docs/robustness.md): the sensor
temperature model, the bias Gauss-Markov processes and the noise restart, the receiver re-sends
its two start-up TXT sentences, and each chunk starts with the vehicle parked.

suite(seed, quick): 24 h (quick: 1 h of 15-minute chunks). run_soak() is what the pytest uses.
"""
from __future__ import annotations

import csv
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from . import eval as ibbeval
from . import logcat

ROOT = Path(__file__).resolve().parents[2]
CHUNK_MIN = 60.0


def _log(msg):
    print(f"bench soak: {msg}", file=sys.stderr, flush=True)


def make_chunk(path: Path, k: int, seed: int, minutes: float, start=None) -> dict:
    """One `ideal` chunk: route from (seed, k), sensors/receiver/vibration from seed."""
    from . import scenario as sc
    from .scenario import scenarios, trajectory

    rng_route = np.random.default_rng(np.random.SeedSequence([seed, k]))
    scen = scenarios.builtin("ideal", rng_route, minutes)
    if start is not None:
        scen["start"] = trajectory.Start(lat_deg=start[0], lon_deg=start[1], h_m=start[2], heading_deg=start[3])
        scen["gnss_ttff_s"] = 0.0
    res = sc.run(scenario=scen, seed=seed, minutes=minutes)
    sc.write_outputs(res, str(path), truth_hz=10)
    return res.info


def truth_end(path: Path):
    (la0, lo0, y0), (la1, lo1, y1) = logcat._truth_ends(f"{path}.truth.csv")
    with open(f"{path}.truth.csv", "rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - 4096))
        last = f.read().decode().strip().splitlines()[-1].split(",")
    return la1, lo1, float(last[3]), y1


def build_drive(work: Path, hours: float, chunk_min: float, seed: int):
    """Generate the chunks (cached by name) and join them. Returns (log path, chunk paths, info)."""
    work.mkdir(parents=True, exist_ok=True)
    n = max(1, int(math.ceil(hours * 60.0 / chunk_min - 1e-9)))
    chunks = []
    start = None
    t0 = time.monotonic()
    for k in range(n):
        p = work / f"soak-s{seed}-m{chunk_min:g}-{k:03d}.ibb"
        if not (p.exists() and Path(f"{p}.truth.csv").exists() and Path(f"{p}.events.csv").exists()):
            _log(f"generating chunk {k + 1}/{n} ({chunk_min:g} min)")
            make_chunk(p, k, seed, chunk_min, start)
        start = truth_end(p)
        chunks.append(p)
    gen_s = time.monotonic() - t0
    drive = work / f"soak-s{seed}-m{chunk_min:g}-x{n}.ibb"
    t0 = time.monotonic()
    fig = logcat.concat(str(drive), [str(c) for c in chunks])
    fig["generate_s"] = gen_s
    fig["concat_s"] = time.monotonic() - t0
    # the joined truth (10 Hz), times moved like the log's
    with open(f"{drive}.truth.csv.part", "w", newline="") as out:
        for k, (c, off) in enumerate(zip(chunks, fig["offsets_s"])):
            with open(f"{c}.truth.csv") as f:
                head = f.readline()
                if k == 0:
                    out.write(head)
                for line in f:
                    t, rest = line.split(",", 1)
                    out.write(f"{float(t) + off:.3f},{rest}")
    os.replace(f"{drive}.truth.csv.part", f"{drive}.truth.csv")
    return drive, chunks, fig


def replay(sim: Path, log: Path, out: Path) -> tuple:
    t0 = time.monotonic()
    r = subprocess.run([str(sim), "replay", str(log), "--out", str(out), "--quiet", "--no-progress"],
                       capture_output=True, text=True)
    wall = time.monotonic() - t0
    if r.returncode != 0:
        raise RuntimeError(f"ibb-sim replay {log.name}: exit {r.returncode}: {r.stderr.strip()[-300:]}")
    import json
    return json.loads((out / "summary.json").read_text()), json.loads((out / "events.json").read_text()), wall


def scan_track(path: Path) -> dict:
    """Rows, rows with a NaN/inf anywhere, positions out of range, sigma figures, states."""
    bad_num = bad_pos = rows = 0
    sig_max = 0.0
    sig_gnss = []
    with open(path, newline="") as f:
        rd = csv.reader(f)
        head = next(rd)
        ix = {c: i for i, c in enumerate(head)}
        for r in rd:
            rows += 1
            vals = []
            for i, v in enumerate(r):
                if i == ix["state"] or v == "":
                    continue
                x = float(v)
                if not math.isfinite(x):
                    bad_num += 1
                    break
                vals.append(x)
            st = r[ix["state"]]
            if st != "NONE":
                lat, lon = float(r[ix["lat_deg"]]), float(r[ix["lon_deg"]])
                if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
                    bad_pos += 1
                s = float(r[ix["sigma_h_m"]]) if r[ix["sigma_h_m"]] else math.nan
                if not (s > 0.0):
                    bad_num += 1
                else:
                    sig_max = max(sig_max, s)
                    if st == "GNSS":
                        sig_gnss.append(s)
    return {"rows": rows, "rows_nan": bad_num, "rows_bad_position": bad_pos, "sigma_h_max_m": round(sig_max, 2),
            "sigma_h_gnss_p99_m": round(float(np.percentile(sig_gnss, 99)), 2) if sig_gnss else None}


def run_soak(hours: float, chunk_min: float, seed: int, work: Path, sim: Path, per_chunk=True) -> dict:
    drive, chunks, fig = build_drive(work, hours, chunk_min, seed)
    _log(f"replaying {fig['duration_s'] / 3600:.2f} h ({fig['epochs']} epochs)")
    s, ev, wall = replay(sim, drive, work / "soak-out")
    rss_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    tr = scan_track(work / "soak-out" / "track.csv")
    truth_ev = ibbeval.load_truth_events(f"{drive}.events.csv")
    coll = [e["t_s"] for e in truth_ev if e["kind"] == "collision"]
    det = ibbeval.match_events([e["t_s"] for e in ev], coll, 1.0)
    nav, _ = ibbeval.evaluate_navigation(ibbeval.load_track(str(work / "soak-out" / "track.csv")),
                                      ibbeval.load_truth(f"{drive}.truth.csv"), truth_ev)
    out = {
        "hours": round(s["duration_s"] / 3600.0, 3), "chunks": len(chunks), "chunk_minutes": chunk_min, "seed": seed,
        "epochs": s["epochs"], "epochs_expected": fig["epochs"], "missed_epochs": s["missed_epochs"],
        "time_reversals": s["time_reversals"], "bad_records": s["bad_records"],
        "gnss_fixes": s["gnss"]["fixes"], "gnss_rejected_sentences": s["gnss"]["rejected"],
        "sensor_errors": sum(s["sensor_errors"].values()),
        "nav_state_s": s["nav_state_epochs"],
        "track_rows": tr["rows"], "track_rows_nan": tr["rows_nan"], "track_rows_bad_position": tr["rows_bad_position"],
        "sigma_h_max_m": tr["sigma_h_max_m"], "sigma_h_gnss_p99_m": tr["sigma_h_gnss_p99_m"],
        "horizontal_error_p95_m": nav["horizontal_m"]["p95"], "horizontal_error_max_m": nav["horizontal_m"]["max"],
        "truth_collisions": len(coll), "events": len(ev), "events_matched": len(det),
        # the flash store's counts: "event_records" (older builds wrote them as a second "records")
        "records": s.get("event_records") or (s.get("records") if "stored" in s.get("records", {}) else None),
        "replay_wall_s": round(wall, 1), "realtime_factor": round(s["duration_s"] / wall) if wall > 0 else None,
        "replay_peak_rss_mb": round(rss_kb / 1024.0, 1),
        "generate_s": round(fig["generate_s"], 1), "concat_s": round(fig["concat_s"], 1),
    }
    if per_chunk:
        n_ev = 0
        for c in chunks:
            _, e2, _ = replay(sim, c, work / "soak-chunk-out")
            n_ev += len(e2)
        out["events_chunks_replayed_alone"] = n_ev
    out["checks"] = checks(out)
    return out


def checks(f: dict) -> dict:
    c = {
        "no NaN or inf in track.csv": f["track_rows_nan"] == 0,
        "no impossible position": f["track_rows_bad_position"] == 0,
        "every epoch replayed, none missed": f["epochs"] == f["epochs_expected"] and f["missed_epochs"] == 0
        and f["time_reversals"] == 0,
        "never DEGRADED (covariance health)": f["nav_state_s"].get("DEGRADED", 0.0) == 0.0,
        "events = truth collisions, all matched": f["events"] == f["truth_collisions"] == f["events_matched"],
    }
    if "events_chunks_replayed_alone" in f:
        c["events = the chunks replayed alone"] = f["events"] == f["events_chunks_replayed_alone"]
    if f.get("records"):
        r = f["records"]
        # the event region holds a few dozen records: every event is in flash, or (store full, the
        # earlier records locked) counted as dropped; none disappears silently
        c["every event in flash, or dropped and counted with the store full"] = (
            r.get("in_flash", 0) + r.get("dropped", 0) == f["events"] and r.get("flash_errors", 0) == 0
            and (r.get("dropped", 0) == 0 or bool(r.get("store_full"))))
    return c


def suite(seed: int, quick: bool) -> dict:
    from .bench import BENCH_DIR, ensure_sim
    sim = ensure_sim()
    hours, chunk = (1.0, 15.0) if quick else (24.0, CHUNK_MIN)
    f = run_soak(hours, chunk, seed, BENCH_DIR / "soak", sim)
    flat = {k: v for k, v in f.items() if not isinstance(v, dict)}
    for k, v in f["nav_state_s"].items():
        flat[f"nav_state_s_{k}"] = v
    if f.get("records"):
        for k, v in f["records"].items():
            flat[f"records_{k}"] = v
    for k, v in f["checks"].items():
        flat[f"check: {k}"] = "ok" if v else "FAILED"
    return flat
