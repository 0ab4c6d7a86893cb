"""The benchmark suites behind ./tools/bench: figures measured on fixed-seed scenarios, never pass/fail.

Each suite builds what it needs (the host-release ibb-sim), generates its scenarios once into
build/bench/ (cached by scenario name, seed, options and a hash of the generator's sources), replays
them and returns a flat dict of figures. Suites are registered in SUITES; later issues add theirs
(calibration, perf).
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "tools"
BENCH_DIR = ROOT / "build" / "bench"
SIM = ROOT / "build" / "host-release" / "host_sim" / "ibb-sim"


class BenchError(Exception):
    pass


def log(msg: str) -> None:
    print(f"bench: {msg}", file=sys.stderr, flush=True)


def run(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-5:]
        raise BenchError(f"{' '.join(str(c) for c in cmd[:3])} ... failed ({r.returncode}): " + " | ".join(tail))
    return r


def ensure_sim() -> Path:
    """Configure and build the host-release preset (incremental: quick when up to date)."""
    if not (ROOT / "build" / "host-release" / "build.ninja").exists():
        log("configuring host-release")
        run(["cmake", "--preset", "host-release"], cwd=ROOT)
    run(["cmake", "--build", "--preset", "host-release", "--target", "ibb-sim"], cwd=ROOT)
    return SIM


def _generator_hash() -> str:
    h = hashlib.sha256()
    for p in sorted((TOOLS / "ibb").rglob("*.py")) + [TOOLS / "ibb-scenario"]:
        if p.name != "bench.py" and p.exists():
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def scenario(name: str, seed: int, minutes: float | None = None) -> Path:
    """Generate (or reuse) a scenario log; returns its path. Truth files sit beside it."""
    BENCH_DIR.mkdir(parents=True, exist_ok=True)
    tag = f"{name}-s{seed}" + (f"-m{minutes:g}" if minutes else "")
    path = BENCH_DIR / f"{tag}.ibb"
    stamp = BENCH_DIR / f"{tag}.stamp"
    want = _generator_hash()
    if path.exists() and stamp.exists() and stamp.read_text().strip() == want:
        return path
    log(f"generating scenario {tag}")
    cmd = [sys.executable, TOOLS / "ibb-scenario", name, "--out", path, "--seed", str(seed)]
    if minutes:
        cmd += ["--minutes", f"{minutes:g}"]
    t0 = time.monotonic()
    run(cmd, cwd=ROOT)
    log(f"generated {tag} in {time.monotonic() - t0:.1f} s")
    stamp.write_text(want + "\n")
    return path


def replay(log_path: Path, out_dir: Path, extra=()) -> dict:
    ensure_sim()
    t0 = time.monotonic()
    run([SIM, "replay", log_path, "--out", out_dir, "--quiet", "--no-progress", *extra], cwd=ROOT)
    wall = time.monotonic() - t0
    summary = json.loads((out_dir / "summary.json").read_text())
    summary["process_wall_s"] = wall
    return summary


def evaluate(log_path: Path, out_dir: Path) -> dict:
    sys.path.insert(0, str(TOOLS))
    from ibb import eval as ibb_eval  # noqa: E402  (tools/ibb is not installed)
    return ibb_eval.evaluate(str(out_dir), f"{log_path}.truth.csv", f"{log_path}.events.csv")


# ------------------------------------------------------------------------------------------------
# Suites

def suite_replay(seed: int, quick: bool) -> dict:
    """Host replay throughput of the `harsh` scenario in the host-release build (best of 3 runs)."""
    lp = scenario("harsh", seed, 10 if quick else None)
    best = None
    for i in range(1 if quick else 3):
        s = replay(lp, BENCH_DIR / f"replay-{seed}")
        if best is None or s["wall_s"] < best["wall_s"]:
            best = s
    return {
        "scenario": "harsh",
        "seed": seed,
        "log_bytes": lp.stat().st_size,
        "epochs": best["epochs"],
        "log_duration_s": best["duration_s"],
        "replay_wall_s": round(best["wall_s"], 4),
        "host_epochs_per_s": round(best["epochs"] / best["wall_s"]) if best["wall_s"] > 0 else None,
        "host_realtime_factor": round(best["duration_s"] / best["wall_s"], 1) if best["wall_s"] > 0 else None,
    }


def _nav_figures(res: dict, prefix: str = "") -> dict:
    nav = res["navigation"]
    out = {
        f"{prefix}horizontal_rms_m": nav["horizontal_m"]["rms"],
        f"{prefix}horizontal_p95_m": nav["horizontal_m"]["p95"],
        f"{prefix}horizontal_max_m": nav["horizontal_m"]["max"],
    }
    for st, v in nav.get("by_state", {}).items():
        if v["epochs"]:
            out[f"{prefix}horizontal_p95_m_{st}"] = v["horizontal_m"]["p95"]
            out[f"{prefix}horizontal_max_m_{st}"] = v["horizontal_m"]["max"]
    outs = [o for o in nav.get("outages", []) if o.get("max_horizontal_m") is not None]
    if outs:
        out[f"{prefix}outages"] = len(outs)
        out[f"{prefix}outage_max_horizontal_m"] = max(o["max_horizontal_m"] for o in outs)
        out[f"{prefix}outage_longest_s"] = max(o["duration_s"] for o in outs)
    cons = nav.get("consistency") or {}
    if cons.get("within_2sigma_fraction") is not None:
        out[f"{prefix}within_2sigma_fraction"] = cons["within_2sigma_fraction"]
    return out


def suite_navigation(seed: int, quick: bool) -> dict:
    """Position error of the `harsh` drive (urban canyons, tunnels) against its truth."""
    lp = scenario("harsh", seed, 10 if quick else None)
    od = BENCH_DIR / f"nav-harsh-{seed}"
    replay(lp, od)
    fig = {"scenario": "harsh", "seed": seed}
    fig.update(_nav_figures(evaluate(lp, od)))
    return fig


def suite_collision(seed: int, quick: bool) -> dict:
    """Detection on `ideal` (20 low-speed collisions), `crash-suite` and `nuisance` (no collision)."""
    fig = {"seed": seed}
    for name, minutes in (("ideal", 30 if quick else None), ("crash-suite", None), ("nuisance", None)):
        lp = scenario(name, seed, minutes)
        od = BENCH_DIR / f"col-{name}-{seed}"
        replay(lp, od)
        det = evaluate(lp, od)["detection"]
        key = name.replace("-", "_")
        fig[f"{key}_truth_collisions"] = det["truth_collisions"]
        fig[f"{key}_detected"] = det["true_positives"]
        fig[f"{key}_missed"] = det["missed"]
        fig[f"{key}_false_alarms"] = det["false_alarms"]
        fig[f"{key}_detection_rate"] = det["detection_rate"]
        fig[f"{key}_false_alarms_per_hour"] = det["false_alarms_per_hour"]
        if det["position_error_m"]["n"]:
            fig[f"{key}_event_position_error_p95_m"] = det["position_error_m"]["p95"]
        if det["delta_v_error_kmh"]["n"]:
            fig[f"{key}_delta_v_error_rms_kmh"] = det["delta_v_error_kmh"]["rms"]
        if det["trigger_latency_s"]["n"]:
            fig[f"{key}_trigger_latency_max_s"] = det["trigger_latency_s"]["max"]
    return fig


SUITES = {
    "replay": suite_replay,
    "navigation": suite_navigation,
    "collision": suite_collision,
}


def _discover() -> None:
    """Suites in tools/ibb/bench_<name>.py: a module-level `suite(seed, quick) -> dict` registers
    as <name> and replaces a built-in suite of the same name (so an issue can take over its suite)."""
    import importlib

    for p in sorted(Path(__file__).parent.glob("bench_*.py")):
        mod = importlib.import_module(f"ibb.{p.stem}")
        fn = getattr(mod, "suite", None)
        if callable(fn):
            SUITES[p.stem[len("bench_"):]] = fn


_discover()


def fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "-" if v is None else str(v)


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="tools/bench", description="Measured figures of Micro-iBB on fixed-seed "
                                 "scenarios (never pass/fail). Suites: " + ", ".join(SUITES))
    ap.add_argument("suites", nargs="*", help="suites to run (default: all)")
    ap.add_argument("--json", action="store_true", help="print one JSON object (flat for one suite)")
    ap.add_argument("--seed", type=int, default=1, help="scenario seed (default 1)")
    ap.add_argument("--quick", action="store_true", help="shorter scenarios (for a quick look)")
    ap.add_argument("--list", action="store_true", help="list the suites and exit")
    a = ap.parse_args(argv)
    if a.list:
        for n, fn in SUITES.items():
            print(f"{n:<12} {(fn.__doc__ or '').strip().splitlines()[0] if fn.__doc__ else ''}")
        return 0
    names = a.suites or list(SUITES)
    for n in names:
        if n not in SUITES:
            print(f"tools/bench: unknown suite '{n}' (have: {', '.join(SUITES)})", file=sys.stderr)
            return 2
    results = {}
    try:
        for n in names:
            log(f"suite {n}")
            t0 = time.monotonic()
            results[n] = SUITES[n](a.seed, a.quick)
            log(f"suite {n} done in {time.monotonic() - t0:.1f} s")
    except BenchError as e:
        print(f"tools/bench: {e}", file=sys.stderr)
        return 1
    if a.json:
        print(json.dumps(results[names[0]] if len(names) == 1 else results, indent=2))
    else:
        stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        print(f"Micro-iBB bench, {stamp}, seed {a.seed}{' (quick)' if a.quick else ''}")
        for n, fig in results.items():
            print(f"\n[{n}]")
            w = max(len(k) for k in fig)
            for k, v in fig.items():
                print(f"  {k:<{w}}  {fmt(v)}")
    return 0
