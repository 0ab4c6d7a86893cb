"""The fault campaign behind tools/ibb-faults: bench scenarios replayed through ibb-sim under each
fault (and some combinations), each checked against the fault-free replay of the same log and the
scenario's truth. Prints `fault | expected | result` with the measured figure.

Faults come from three places:
  - `ibb-sim replay --fault SPEC` (host_sim/faults.h): bus, identity, frozen sensors, receiver bytes,
    dropped/late epochs, clock jumps; they reach the real drivers through the host board;
  - tools/ibb/logmutate.py: a receiver that reports valid-looking but wrong fixes (absurd positions,
    a jumping UTC time, multipath jumps of 50-500 m), written into the log's NMEA with good checksums;
  - the record and calibration owners' power-cut tests (GoogleTest cases whose name contains
    'PowerCut'), run from a host test build; SKIP when that build or those tests do not exist.

Every window is placed by the campaign itself from the truth: away from collisions (+-5 s), and
for the GNSS faults where the fault-free run is in GNSS state, so a different seed still tests the
same thing. Results: PASS, FAIL, KNOWN (fails, listed in KNOWN_GAPS with the reason: a limitation
found by this campaign and reported, not hidden), SKIP (the test it needs is not built).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, List, Optional

import numpy as np

from . import eval as ibbeval
from . import log as ibblog
from . import logmutate

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "tools"
EPOCH_HZ = 200

# name -> why it fails (found by this campaign; the owners were told). A KNOWN row that starts to
# pass is reported as FAIL("known gap now passes") so the list is kept true. Rows named in
# KNOWN_WHOLE_ONLY fail on the whole campaign only (the --quick cut passes them): there they are
# ordinary rows.
KNOWN_WHOLE_ONLY = {"i2c-nack + uart-noise"}
KNOWN_GAPS: dict = {
    # empty since 14 Dec 2026: "i2c-nack + uart-noise" (whole crash-suite, 22.3 m in GNSS state against
    # 16.7 m allowed) passes with the navigator's receiver error states (15.7 m, fault-free 7.2 m);
    # docs/robustness.md, finding 14
}


class CampaignError(Exception):
    pass


def _utc_s(text):
    """Seconds since the epoch of an events.json UTC string (2024-05-14T09:01:46.685Z)."""
    from datetime import datetime, timezone
    return datetime.strptime(text, "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=timezone.utc).timestamp()


def _log(msg):
    print(f"ibb-faults: {msg}", file=sys.stderr, flush=True)


# ---- running -------------------------------------------------------------------------------------

def default_sim() -> Path:
    env = os.environ.get("IBB_SIM")
    if env:
        return Path(env)
    for p in ("build/host-release/host_sim/ibb-sim", "build/host/host_sim/ibb-sim"):
        if (ROOT / p).exists():
            return ROOT / p
    raise CampaignError("ibb-sim not built: cmake --preset host-release && cmake --build --preset host-release "
                        "(or set IBB_SIM / --sim)")


@dataclass
class Run:
    summary: dict
    events: list
    track: dict
    out: Path
    stderr: str


def replay(sim: Path, log_path: Path, out: Path, faults=()) -> Run:
    cmd = [str(sim), "replay", str(log_path), "--out", str(out), "--quiet", "--no-progress"]
    for f in faults:
        cmd += ["--fault", f]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    if r.returncode not in (0, 1) or not (out / "summary.json").exists():
        tail = (r.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise CampaignError(f"{' '.join(cmd[3:])}: ibb-sim exit {r.returncode}: {tail}")
    s = json.loads((out / "summary.json").read_text())
    ev = json.loads((out / "events.json").read_text())
    tr = load_track_lenient(out / "track.csv")
    return Run(s, ev, tr, out, r.stderr)


def load_track_lenient(path: Path) -> dict:
    """track.csv as arrays like ibb.eval.load_track, but a value out of range or not finite is kept
    (counted in 'bad_rows') instead of refused: the campaign measures damaged outputs too."""
    import csv
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    cols = [c for c in ibbeval.TRACK_COLUMNS if c != "state"]
    out = {c: np.array([float(r[c]) if r.get(c) not in (None, "") else math.nan for r in rows]) for c in cols}
    out["state"] = [r.get("state", "") for r in rows]
    has = np.array([s != "NONE" for s in out["state"]], dtype=bool)
    bad = has & ~(np.isfinite(out["lat_deg"]) & np.isfinite(out["lon_deg"]) & (np.abs(out["lat_deg"]) <= 90.0)
                  & (np.abs(out["lon_deg"]) <= 180.0))
    out["bad_rows"] = int(np.sum(bad))
    out["path"] = str(path)
    return out


@dataclass
class Scenario:
    name: str                 # key used in the table
    gen: str                  # ibb-scenario name
    minutes: Optional[float]
    log: Path = None
    truth: dict = None
    truth_events: list = None
    collisions: list = None   # truth collision times
    base: Run = None

    @property
    def duration(self):
        return float(self.truth["t_s"][-1])


def generate(work: Path, sc: Scenario, seed: int) -> None:
    # the length is part of the name: a --quick log must not be reused by the whole campaign
    sc.log = work / (f"{sc.name}-s{seed}" + (f"-m{sc.minutes:g}" if sc.minutes else "") + ".ibb")
    if not sc.log.exists() or not Path(f"{sc.log}.truth.csv").exists():
        cmd = [sys.executable, str(TOOLS / "ibb-scenario"), sc.gen, "--out", str(sc.log), "--seed", str(seed)]
        if sc.minutes:
            cmd += ["--minutes", f"{sc.minutes:g}"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        if r.returncode != 0:
            raise CampaignError(f"ibb-scenario {sc.gen}: {r.stderr.strip()[-300:]}")
    sc.truth = ibbeval.load_truth(f"{sc.log}.truth.csv")
    sc.truth_events = ibbeval.load_truth_events(f"{sc.log}.events.csv")
    sc.collisions = [e["t_s"] for e in sc.truth_events if e["kind"] == "collision"]


# ---- measurements --------------------------------------------------------------------------------

def speed_at(sc: Scenario, t):
    return float(np.hypot(np.interp(t, sc.truth["t_s"], sc.truth["vn_mps"]),
                          np.interp(t, sc.truth["t_s"], sc.truth["ve_mps"])))


def quiet_window(sc: Scenario, length: float, need_gnss=False, after=0.3, moving=True, exclude=()):
    """Earliest [t0, t0+length) after `after` of the drive with no collision within 5 s, the vehicle
    moving (> 2 m/s) at t0 and, with need_gnss, the fault-free run in GNSS state all the way to
    10 s after the window."""
    st = np.array(sc.base.track["state"])
    tt = sc.base.track["t_s"]
    t0 = max(after * sc.duration, 10.0)
    while t0 + length + 15.0 < sc.duration:
        t1 = t0 + length
        ok = all(not (t0 - 5.0 <= c <= t1 + 5.0) for c in sc.collisions)
        ok = ok and all(not (t0 - 5.0 <= x <= t1 + 5.0) for x in exclude)
        if ok and moving:
            ok = speed_at(sc, t0) > 2.0
        if ok and need_gnss:
            m = (tt >= t0 - 2.0) & (tt <= t1 + 10.0)
            ok = m.any() and bool(np.all(st[m] == "GNSS"))
        if ok:
            return round(t0, 1), round(t1, 1)
        t0 += 1.0
    raise CampaignError(f"{sc.name}: no quiet window of {length} s")


def horiz_err(sc: Scenario, run: Run):
    e = ibbeval.nav_errors(run.track, sc.truth)
    return run.track["t_s"], e["horizontal_m"]


def gnss_state_max_err(sc: Scenario, run: Run) -> float:
    """Largest horizontal error on track rows where the navigator says GNSS (a false fix taken
    shows here; dead reckoning drift in a tunnel does not)."""
    t, e = horiz_err(sc, run)
    g = np.array(run.track["state"]) == "GNSS"
    v = e[g & np.isfinite(e)]
    return float(v.max()) if v.size else math.nan


def max_in(t, v, t0, t1):
    m = (t >= t0) & (t <= t1) & np.isfinite(v)
    return float(np.max(v[m])) if m.any() else math.nan


def match_events(base: list, ev: list, shift_after=None, tol=0.5):
    """Events of a faulted run against the fault-free run. shift_after=(T, dt): base events after
    log time T are expected dt later (a device-clock jump). Returns (matched, missing, extra,
    max |delta-V difference| km/h)."""
    bt = []
    for e in base:
        t = e["t_s"]
        if shift_after and t >= shift_after[0]:
            t += shift_after[1]
        bt.append((t, e["delta_v_kmh"]))
    used = set()
    dv = 0.0
    for e in ev:
        best = None
        for i, (t, d) in enumerate(bt):
            if i not in used and abs(t - e["t_s"]) <= tol and (best is None or abs(t - e["t_s"]) < abs(bt[best][0] - e["t_s"])):
                best = i
        if best is not None:
            used.add(best)
            dv = max(dv, abs(bt[best][1] - e["delta_v_kmh"]))
    matched = len(used)
    return matched, len(bt) - matched, len(ev) - matched, dv


def match_rel_dv(base, ev, shift_after=None, tol=0.5):
    """Largest |delta-V change| relative to the fault-free event, over the matched events."""
    worst = 0.0
    for e in ev:
        for b in base:
            t = b["t_s"] + (shift_after[1] if shift_after and b["t_s"] >= shift_after[0] else 0.0)
            if abs(t - e["t_s"]) <= tol and b["delta_v_kmh"]:
                worst = max(worst, abs(e["delta_v_kmh"] / b["delta_v_kmh"] - 1.0))
                break
    return worst


def ev_same(sc, run, dv_tol=1.0, dv_rel=None, **kw):
    m, miss, extra, dv = match_events(sc.base.events, run.events, **kw)
    ok = miss == 0 and extra == 0 and dv <= dv_tol
    if dv_rel is not None:
        r = match_rel_dv(sc.base.events, run.events, **kw)
        ok = miss == 0 and extra == 0 and r <= dv_rel
        return ok and run.track.get("bad_rows", 0) == 0, (
            f"events {m}/{len(sc.base.events)} (missing {miss}, extra {extra}, largest delta-V change "
            f"{100 * r:.1f} %, {dv:.2f} km/h)")
    bad = run.track.get("bad_rows", 0)
    return ok and bad == 0, (f"events {m}/{len(sc.base.events)} (missing {miss}, extra {extra}, max dDV {dv:.2f} km/h)" +
                             (f"; {bad} track rows with an impossible position" if bad else ""))


def recovery_s(run: Run, t1):
    """Seconds from t1 to the first GNSS-state track row at or after it (inf if none)."""
    st = np.array(run.track["state"])
    m = (run.track["t_s"] >= t1) & (st == "GNSS")
    return float(run.track["t_s"][m][0] - t1) if m.any() else math.inf


def gnss_rows(run: Run, t0, t1):
    st = np.array(run.track["state"])
    m = (run.track["t_s"] >= t0) & (run.track["t_s"] < t1)
    return int(np.sum(st[m] == "GNSS")), int(np.sum(m))


# ---- cases ---------------------------------------------------------------------------------------

@dataclass
class Case:
    name: str
    scenario: str
    expected: str
    faults: Callable = None      # sc -> list of --fault specs
    mutate: Callable = None      # sc -> list of logmutate specs
    check: Callable = None       # (sc, run, ctx) -> (ok, measured)
    quick: bool = True
    gtest: str = None            # gtest filter for the power-cut rows
    qemu: str = None             # the watchdog rows: which line of the QEMU test image's report
    ctx: dict = field(default_factory=dict)


def _w(sc, key, length, **kw):
    """A window cached on the scenario (so every case of one kind shares it)."""
    cache = sc.__dict__.setdefault("_windows", {})
    k = (key, length, tuple(sorted(kw.items())))
    if k not in cache:
        cache[k] = quiet_window(sc, length, **kw)
    return cache[k]


def _bus_check(part_keys, other_keys, window_s):
    def chk(sc, run, ctx):
        t0, t1 = ctx["win"]
        n = int(round((t1 - t0) * EPOCH_HZ))
        errs = run.summary["sensor_errors"]
        ok = all(n * 0.95 <= errs[k] <= n + EPOCH_HZ for k in part_keys) and all(errs[k] == 0 for k in other_keys)
        e_ok, e_txt = ev_same(sc, run)
        return ok and e_ok, (" ".join(f"{k} errors {errs[k]}" for k in part_keys) +
                             f" for a {n}-epoch window; {e_txt}")
    return chk


def cases() -> List[Case]:
    C = []

    def add(**kw):
        C.append(Case(**kw))

    W = 1.0   # bus fault window, s
    for name, spec, parts, others, what in (
            ("i2c-nack", "i2c-nack", ("accel", "mag"), ("gyro",), "I2C NACK"),
            ("i2c-stuck", "i2c-stuck", ("accel", "mag"), ("gyro",), "I2C bus held low"),
            ("spi-garbage", "spi-garbage", ("gyro",), ("accel", "mag"), "SPI returns garbage")):
        add(name=name, scenario="crash",
            expected=f"{what} for {W:g} s while driving: reads of the part fail and are counted for the window only "
                     f"(at most 1 s more before the re-init), the bus is recovered, every collision recorded as without the fault",
            faults=lambda sc, s=spec: [f"{s}@{_w(sc, 'bus', W)[0]}:{_w(sc, 'bus', W)[1]}"],
            check=_bus_check(parts, others, W), ctx={"winf": lambda sc: _w(sc, "bus", W)})

    def all_epochs(key, expect_events):
        def chk(sc, run, ctx):
            n = run.summary["epochs"]
            e = run.summary["sensor_errors"][key]
            ident = "identity mismatch" in run.stderr
            if expect_events:
                e_ok, e_txt = ev_same(sc, run)
            else:
                e_ok, e_txt = len(run.events) == 0, f"{len(run.events)} events"
            emax, bmax = gnss_state_max_err(sc, run), gnss_state_max_err(sc, sc.base)
            pos = sum(s != "NONE" for s in run.track["state"])
            pos_b = sum(s != "NONE" for s in sc.base.track["state"])
            nav_ok = pos >= 0.95 * pos_b and (emax <= bmax + 10.0 or not math.isfinite(emax))
            pm = run.summary.get("parts_missing")
            return (ident and e >= n - 1 and e_ok and nav_ok and pm == [key],
                    f"{key} errors {e}/{n} epochs, identity {'reported' if ident else 'NOT reported'}, "
                    f"parts_missing {pm}; {e_txt}; "
                    f"positions on {pos}/{pos_b} rows, max error in GNSS state {emax:.1f} m (fault-free {bmax:.1f} m)")
        return chk

    add(name="accel-id", scenario="crash",
        expected="accelerometer with a wrong WHO_AM_I at boot: refused and reported, counted on every epoch; "
                 "no delta-V so no event can be detected (stated); positions go on (>= 95 % of the rows, "
                 "error in GNSS state at most 10 m above the fault-free run's)",
        faults=lambda sc: ["accel-id=0x32"], check=all_epochs("accel", False))
    add(name="mag-id", scenario="crash",
        expected="magnetometer with a wrong identity: magnetometer refused and reported; the accelerometer of the "
                 "same package keeps working, every collision recorded",
        faults=lambda sc: ["mag-id=0x11"],
        check=lambda sc, run, ctx: (
            lambda ok_txt: (ok_txt[0] and run.summary["sensor_errors"]["accel"] == 0 and
                            run.summary.get("parts_missing") == ["mag"],
                            f"accel errors {run.summary['sensor_errors']['accel']}, mag errors "
                            f"{run.summary['sensor_errors']['mag']}, parts_missing {run.summary.get('parts_missing')}; "
                            f"{ok_txt[1]}"))(ev_same(sc, run)))
    add(name="gyro-id", scenario="crash",
        expected="gyro with a wrong identity (an L3GD20H): refused and reported, counted on every epoch; "
                 "collisions still detected on the accelerometer, positions go on (>= 95 % of the rows, error in GNSS "
                 "state at most 10 m above the fault-free run's)",
        faults=lambda sc: ["gyro-id=0xD7"], check=all_epochs("gyro", True))

    def frozen(key):
        def chk(sc, run, ctx):
            t0, t1 = ctx["win"]
            n = int(round((t1 - t0) * EPOCH_HZ))
            st = run.summary["stale_samples"].get(key)
            e_ok, e_txt = ev_same(sc, run)
            if st is None:
                return False, f"no {key} stale counter in summary.json; {e_txt}"
            return abs(st - n) <= 2 and e_ok, f"{key} stale {st} for a {n}-epoch window; {e_txt}"
        return chk

    for key in ("accel", "gyro", "mag"):
        add(name=f"{key}-frozen", scenario="crash",
            expected=f"{key} data registers stop updating for 5 s: every stale epoch flagged (stale_samples), "
                     "collisions outside the window recorded",
            faults=lambda sc, k=key: [f"{k}-frozen@{_w(sc, 'frz', 5.0)[0]}:{_w(sc, 'frz', 5.0)[1]}"],
            check=frozen(key), ctx={"winf": lambda sc: _w(sc, "frz", 5.0)})

    def gone(parts, sensor):
        def chk(sc, run, ctx):
            T = ctx["T"]
            n = run.summary["epochs"] - int(round(T * EPOCH_HZ))
            errs = run.summary["sensor_errors"]
            part_ok = all(abs(errs[k] - n) <= 2 for k in parts)
            before = [e for e in sc.base.events if e["t_s"] < T]
            m, miss, extra, _ = match_events(before, [e for e in run.events if e["t_s"] < T])
            after = [e for e in run.events if e["t_s"] >= T]
            g, _ = gnss_rows(run, T + 5, sc.duration)
            if sensor == "accel":
                ev_ok = miss == 0 and extra == 0 and not after
            else:
                ev_ok = miss == 0 and extra == 0 and len(after) == len([e for e in sc.base.events if e["t_s"] >= T])
            return (part_ok and ev_ok and g > 0,
                    f"from t={T:g} s: " + " ".join(f"{k} errors {errs[k]}/{n}" for k in parts) +
                    f"; events before {m}/{len(before)}, after {len(after)}; {g} GNSS rows after")
        return chk

    add(name="accel+mag gone", scenario="crash",
        expected="LSM303DLHC stops answering mid-drive for good: every later read counted, events before it kept, "
                 "none invented after (no accelerometer: none can be detected), GNSS track goes on",
        faults=lambda sc: [f"i2c-nack@{round(sc.duration * 0.6, 1)}"],
        check=gone(("accel", "mag"), "accel"), ctx={"Tf": lambda sc: round(sc.duration * 0.6, 1)})
    add(name="gyro gone", scenario="crash",
        expected="L3GD20 returns garbage from mid-drive on: every later read counted, collisions still detected "
                 "on the accelerometer, GNSS track goes on",
        faults=lambda sc: [f"spi-garbage@{round(sc.duration * 0.6, 1)}"],
        check=gone(("gyro",), "gyro"), ctx={"Tf": lambda sc: round(sc.duration * 0.6, 1)})

    def silent(sc, run, ctx):
        t0, t1 = ctx["win"]
        g_in, tot = gnss_rows(run, t0 + 2.0, t1)
        g_after, tot_after = gnss_rows(run, t1 + 5.0, t1 + 10.0)
        t, e = horiz_err(sc, run)
        emax = max_in(t, e, t0, t1 + 10.0)
        e_ok, e_txt = ev_same(sc, run)
        return (g_in == 0 and tot > 0 and g_after == tot_after and tot_after > 0 and emax < 50.0 and e_ok,
                f"GNSS rows in gap {g_in}/{tot}, GNSS again {recovery_s(run, t1):.1f} s after, 5-10 s after {g_after}/{tot_after}; "
                f"max error through the gap {emax:.1f} m; {e_txt}")

    add(name="uart-silent", scenario="crash",
        expected="receiver silent 20 s while driving: dead reckoning through the gap (no GNSS state, error < 50 m), "
                 "GNSS again within 5 s of the receiver's return, collisions recorded",
        faults=lambda sc: [f"uart-silent@{_w(sc, 'gap', 20.0, need_gnss=True)[0]}:{_w(sc, 'gap', 20.0, need_gnss=True)[1]}"],
        check=silent, ctx={"winf": lambda sc: _w(sc, "gap", 20.0, need_gnss=True)})

    def no_false_fix(limit_m):
        def chk(sc, run, ctx):
            emax = gnss_state_max_err(sc, run)
            bmax = gnss_state_max_err(sc, sc.base)
            rej = run.summary["gnss"]["rejected"]
            e_ok, e_txt = ev_same(sc, run)
            return (rej > 0 and emax <= bmax + limit_m and e_ok,
                    f"{rej} sentences rejected, {run.summary['gnss']['fixes']} fixes; max error in GNSS state {emax:.1f} m "
                    f"(fault-free {bmax:.1f} m); {e_txt}")
        return chk

    for name, spec, what in (("uart-noise", "uart-noise=20000", "2 % of received bytes with a flipped bit"),
                             ("uart-loss", "uart-loss=20000", "2 % of received bytes lost")):
        add(name=name, scenario="crash",
            expected=f"{what}, whole drive: damaged sentences rejected by checksum, no false fix taken "
                     "(max error while in GNSS state at most 10 m above the fault-free run's), collisions recorded",
            faults=lambda sc, s=spec: [s], check=no_false_fix(10.0))

    def dropped(sc, run, ctx):
        s = run.summary
        ok = (s["missed_epochs"] == s["dropped_epochs"] and s["epochs"] + s["dropped_epochs"] == sc.base.summary["epochs"]
              and s["dropped_epochs"] > 0)
        e_ok, e_txt = ev_same(sc, run, dv_rel=0.05)
        return ok and e_ok, (f"dropped {s['dropped_epochs']}, counted missed {s['missed_epochs']}, "
                             f"run {s['epochs']} + dropped = {s['epochs'] + s['dropped_epochs']} of "
                             f"{sc.base.summary['epochs']}; {e_txt}")

    add(name="drop-epochs", scenario="crash",
        expected="5 % of epochs never run (a stalled loop): each one counted as missed, the rest run, collisions recorded "
                 "with delta-V within 5 % of the fault-free value (a missed epoch's share of the pulse bridged)",
        faults=lambda sc: ["drop-epochs=50"], check=dropped)

    def late(sc, run, ctx):
        # With a receiver: within 5 m of the fault-free run. Dead reckoning through the crash suite's
        # 131 s tunnel with three collisions in it reaches 300+ m, and that maximum moves by more than
        # 5 m with any timing change at all (measured: 0.5 ms of jitter +6 m, 2 ms -1.6 m with the
        # 17-state filter): there the bound is 10 % of the fault-free maximum.
        s = run.summary
        t, e = horiz_err(sc, run)
        tb, eb = horiz_err(sc, sc.base)
        m, mb = float(np.nanmax(e)), float(np.nanmax(eb))
        g, gb = gnss_state_max_err(sc, run), gnss_state_max_err(sc, sc.base)
        e_ok, e_txt = ev_same(sc, run)
        ok = g - gb < 5.0 and m - mb < max(5.0, 0.1 * mb)
        return (s["missed_epochs"] == 0 and s["late_epochs"] > 0 and ok and e_ok,
                f"{s['late_epochs']} late epochs, {s['missed_epochs']} missed; max error in GNSS state {g - gb:+.1f} m "
                f"vs fault-free ({g:.1f} m), overall {m - mb:+.1f} m ({m:.1f} m, allowed {max(5.0, 0.1 * mb):.1f}); {e_txt}")

    add(name="late-epochs", scenario="crash",
        expected="every epoch up to 2 ms late (jitter below one period): nothing missed, navigation within 5 m of "
                 "the fault-free run in GNSS state (and within 10 % of its maximum in dead reckoning), collisions recorded",
        faults=lambda sc: ["late-epochs=2000"], check=late)

    def cjump(sc, run, ctx):
        T = ctx["T"]
        s = run.summary
        e_ok, e_txt = ev_same(sc, run, shift_after=(T, 1.0))
        # the UTC of an event is the receiver's time carried forward by the smoothed log-to-UTC offset
        # (firmware/nav fix_latency), which restarts at the step: within the sentence timing's 0.1 s
        utc_ok = all(a.get("utc") is not None and b.get("utc") is not None and
                     abs(_utc_s(a["utc"]) - _utc_s(b["utc"])) <= 0.1
                     for a, b in zip(sc.base.events, run.events)) \
            if len(sc.base.events) == len(run.events) else False
        return (abs(s["missed_epochs"] - 200) <= 1 and e_ok and utc_ok,
                f"missed {s['missed_epochs']} (1 s = 200 epochs); device-time events after the jump 1 s later; "
                f"{e_txt}; UTC of every event {'unchanged (within 0.1 s)' if utc_ok else 'CHANGED'}")

    add(name="clock-jump", scenario="crash",
        expected="device clock jumps +1 s mid-drive: the span is counted as missed epochs, events keep their "
                 "receiver UTC (within 0.1 s), device-time stamps after the jump move by the jump, collisions recorded",
        faults=lambda sc: [f"clock-jump=1000000@{round(sc.duration * 0.45, 1)}"], check=cjump,
        ctx={"Tf": lambda sc: round(sc.duration * 0.45, 1)})

    # ---- receiver reporting wrong fixes (tools/ibb/logmutate.py) ----
    def rejected_jump(limit_m):
        def chk(sc, run, ctx):
            t0, t1 = ctx["win"]
            t, e = horiz_err(sc, run)
            tb, eb = horiz_err(sc, sc.base)
            emax = max_in(t, e, t0, t1 + 10.0)
            bmax = max_in(tb, eb, t0, t1 + 10.0)
            e_ok, e_txt = ev_same(sc, run)
            late = max_in(t, e, t1 + 20.0, t1 + 30.0)
            return (emax - bmax <= limit_m and e_ok,
                    f"max error {t0:g}-{t1 + 10:g} s: {emax:.1f} m (fault-free {bmax:.1f} m, allowed +{limit_m:g}); "
                    f"20-30 s after: {late:.1f} m; {e_txt}")
        return chk

    for kind, what in (("far", "a fix at 89.99 N 179.99 E"), ("null", "a fix at 0 N 0 E"),
                       ("alt", "GGA altitude 99 999.9 m"), ("speed", "RMC/VTG speed 9999 kn")):
        add(name=f"gnss-absurd-{kind}", scenario="crash",
            expected=f"receiver reports {what} for 10 s (good checksums): rejected, the track stays within 5 m of "
                     "the fault-free run's error, collisions recorded",
            mutate=lambda sc, k=kind: [f"absurd={_w(sc, 'abs', 10.0, need_gnss=True)[0]}:{_w(sc, 'abs', 10.0, need_gnss=True)[1]}:{k}"],
            check=rejected_jump(5.0), ctx={"winf": lambda sc: _w(sc, "abs", 10.0, need_gnss=True)})

    for secs, what in ((3600, "+1 h"), (-86400, "-1 day")):
        add(name=f"gnss-time-jump{'+' if secs > 0 else ''}{secs}", scenario="crash",
            expected=f"receiver UTC jumps {what} mid-drive (position right): navigation unaffected (within 5 m of "
                     "the fault-free error), collisions recorded",
            mutate=lambda sc, s=secs: [f"time-jump={_w(sc, 'abs', 10.0, need_gnss=True)[0]}:{s}"],
            check=rejected_jump(5.0), ctx={"winf": lambda sc: _w(sc, "abs", 10.0, need_gnss=True)}, quick=secs > 0)

    for dist in (50, 150, 500):
        add(name=f"multipath-{dist}m", scenario="crash",
            expected=f"fixes jump {dist} m sideways for 6 s (a multipath jump): gated out, the track moves less than "
                     f"10 % of the jump ({dist / 10:g} m) beyond the fault-free error, collisions recorded",
            mutate=lambda sc, d=dist: [f"multipath={_w(sc, 'mp', 6.0, need_gnss=True)[0]}:{_w(sc, 'mp', 6.0, need_gnss=True)[1]}:{d}:90"],
            check=rejected_jump(dist / 10.0), ctx={"winf": lambda sc: _w(sc, "mp", 6.0, need_gnss=True)})

    # ---- combinations ----
    def combo_nack_noise(sc, run, ctx):
        ok1, t1 = _bus_check(("accel", "mag"), ("gyro",), W)(sc, run, ctx)
        ok2, t2 = no_false_fix(10.0)(sc, run, ctx)
        return ok1 and ok2, t1.split(";")[0] + "; " + t2

    add(name="i2c-nack + uart-noise", scenario="crash",
        expected="1 s I2C NACK with 0.5 % flipped receiver bytes: bus recovered after the window, damaged sentences rejected, "
                 "no false fix taken (max error in GNSS state at most 10 m above the fault-free run's), collisions recorded",
        faults=lambda sc: [f"i2c-nack@{_w(sc, 'bus', W)[0]}:{_w(sc, 'bus', W)[1]}", "uart-noise=5000"],
        check=combo_nack_noise, ctx={"winf": lambda sc: _w(sc, "bus", W)})

    def combo_gyro_silent(sc, run, ctx):
        t0, t1 = ctx["win"]
        n = int(round((t1 - t0) * EPOCH_HZ))
        st = run.summary["stale_samples"]["gyro"]
        rec = recovery_s(run, t1)
        e_ok, e_txt = ev_same(sc, run)
        return (abs(st - n) <= 2 and rec <= 12.0 and e_ok,
                f"gyro stale {st}/{n}; GNSS state again {rec:.1f} s after the receiver's return; {e_txt}")

    add(name="gyro-frozen + uart-silent", scenario="crash",
        expected="gyro frozen during a 20 s receiver silence (dead reckoning on a stuck gyro): stale epochs flagged, "
                 "GNSS state again within 12 s of the receiver's return (at most 10 gated fixes, then the position is reset "
                 "to the receiver's), collisions recorded",
        faults=lambda sc: [f"gyro-frozen@{_w(sc, 'gap', 20.0, need_gnss=True)[0]}:{_w(sc, 'gap', 20.0, need_gnss=True)[1]}",
                           f"uart-silent@{_w(sc, 'gap', 20.0, need_gnss=True)[0]}:{_w(sc, 'gap', 20.0, need_gnss=True)[1]}"],
        check=combo_gyro_silent, ctx={"winf": lambda sc: _w(sc, "gap", 20.0, need_gnss=True)})

    def combo_clock(sc, run, ctx):
        s = run.summary
        T = ctx["T"]
        e_ok, e_txt = ev_same(sc, run, shift_after=(T, 1.0), dv_rel=0.15)
        extra = s["missed_epochs"] - s["dropped_epochs"]
        return (abs(extra - 200) <= 2 and e_ok,
                f"missed {s['missed_epochs']} = dropped {s['dropped_epochs']} + jump {extra}; {e_txt}")

    add(name="drop + late + clock-jump + uart-loss", scenario="crash",
        expected="2 % dropped, 1 ms late, +1 s clock jump and 0.5 % byte loss together: missed = dropped + the jump's "
                 "200, collisions recorded (delta-V within 15 %: see drop-epochs)",
        faults=lambda sc: ["drop-epochs=20", "late-epochs=1000", f"clock-jump=1000000@{round(sc.duration * 0.45, 1)}",
                           "uart-loss=5000"],
        check=combo_clock, ctx={"Tf": lambda sc: round(sc.duration * 0.45, 1)})

    add(name="multipath-150m + uart-loss", scenario="crash",
        expected="a 150 m jump while 0.5 % of bytes are lost: still gated out (track within 15 m of the fault-free error)",
        faults=lambda sc: ["uart-loss=5000"],
        mutate=lambda sc: [f"multipath={_w(sc, 'mp', 6.0, need_gnss=True)[0]}:{_w(sc, 'mp', 6.0, need_gnss=True)[1]}:150:90"],
        check=lambda sc, run, ctx: (lambda r: (r[0], r[1]))(rejected_jump(15.0)(sc, run, ctx)),
        ctx={"winf": lambda sc: _w(sc, "mp", 6.0, need_gnss=True)}, quick=False)

    # ---- damaged log (the replay path itself) ----
    def damaged(sc, run, ctx):
        s = run.summary
        m, miss, extra, dv = match_events(sc.base.events, run.events)
        return (s["bad_records"] > 0 and miss <= 1 and extra == 0,
                f"{ctx['flips']} bytes flipped: {s['bad_records']} bad records, {s['skipped_bytes']} bytes skipped, "
                f"{s['epochs']}/{sc.base.summary['epochs']} epochs; events {m}/{len(sc.base.events)} (extra {extra})")

    add(name="log bit flips", scenario="crash",
        expected="200 random bytes of the stored log flipped: bad records counted and skipped (resynchronised), "
                 "replay completes, no invented event, at most one lost",
        check=damaged, ctx={"flip": 200})

    # ---- natural multipath of the harsh scenario (no injection) ----
    def natural(sc, run, ctx):
        jumps = [e for e in sc.truth_events if e["kind"] == "multipath_jump"]
        if not jumps:
            return False, "no multipath_jump in this scenario's truth"
        t, e = horiz_err(sc, run)
        worst = []
        for j in jumps:
            d = float(j["note"].split()[1]) if j["note"].startswith("offset") else math.nan
            # what the jump adds to the canyon's own error: the largest error in the jump (and 5 s
            # after) above the error when it started. (The error itself, against 20 % of the jump,
            # was at the canyon's ordinary 10 m for the smallest, 51 m jumps: 10.1 m at its start.)
            t0 = j["t_s"]
            emax = max_in(t, e, t0, t0 + (j["duration_ms"] or 0) / 1000.0 + 5.0)
            e0 = max_in(t, e, t0 - 0.5, t0)
            rise = emax - e0
            worst.append((rise / d if d else math.nan, rise, emax, d))
        r, rise, emax, d = max(worst)
        return r < 0.1, (f"{len(jumps)} jump(s); worst: +{rise:.1f} m (to {emax:.1f} m) during a {d:g} m jump "
                         f"({100 * r:.1f} %)")

    add(name="harsh: canyon multipath", scenario="harsh",
        expected="the harsh scenario's own multipath jumps (canyon, log-uniform 50-500 m): the error grows by less "
                 "than 10 % of the jump during it", check=natural, quick=False)

    # ---- power cuts: the owners' tests ----
    add(name="power cut: record write", scenario=None,
        expected="power lost at every step of an event record write: every record committed before survives, the "
                 "interrupted one is absent or whole (owner's test, firmware/record)", gtest="*PowerCut*:*Powercut*:*power_cut*:*PowerLoss*",
        ctx={"binary": "record"})
    add(name="power cut: calibration save", scenario=None,
        expected="power lost at every step of a calibration save: the previous or the new calibration loads, never "
                 "a mix (owner's test, firmware/calib)", gtest="*PowerCut*:*Powercut*:*power_cut*:*PowerLoss*",
        ctx={"binary": "calib"})

    # ---- watchdog: the QEMU test image (hal/qemu_m4/wdt_test.c) ----
    add(name="watchdog: hung loop (QEMU)", scenario=None,
        expected="the application's loop hangs on purpose after a crash pulse (test-only image ibb-qemu-wdt under "
                 "QEMU mps2-an386): the CMSDK watchdog's interrupt records the cause, its reset reboots the image, "
                 "console status reports 'reset cause: watchdog', every event record committed before the hang is "
                 "still in flash", qemu="reset")
    add(name="watchdog: reset mid-event", scenario=None,
        expected="the event being measured when the loop hung (triggered, record not committed yet) is in flash "
                 "after the reset, finished from the recorder's sealed .noinit RAM and marked recovered (reset cause "
                 "watchdog, complete file recorded: no)", qemu="event")
    return C


SCENARIOS_QUICK = {"crash": ("crash-suite", 4.0)}
SCENARIOS_FULL = {"crash": ("crash-suite", None), "harsh": ("harsh", 8.0)}


# ---- the power-cut rows --------------------------------------------------------------------------

def run_gtest_rows(case: Case, test_dir: Path):
    """Run every gtest binary under test_dir whose name contains ctx['binary'] with the case's filter."""
    d = test_dir / "tests"
    try:
        shown = d.relative_to(ROOT)
    except ValueError:
        shown = d
    bins = sorted(p for p in d.glob(f"*{case.ctx['binary']}*_test") if os.access(p, os.X_OK)) if d.is_dir() else []
    if not bins:
        return "SKIP", f"no {case.ctx['binary']} test binary in {shown} (build the host preset)"
    found, passed, names = 0, 0, []
    for b in bins:
        r = subprocess.run([str(b), f"--gtest_filter={case.gtest}", "--gtest_list_tests"], capture_output=True,
                           text=True, timeout=120)
        listed = [ln.strip() for ln in r.stdout.splitlines() if ln.startswith("  ")]
        if not listed:
            continue
        found += len(listed)
        r = subprocess.run([str(b), f"--gtest_filter={case.gtest}", "--gtest_brief=1"], capture_output=True,
                           text=True, timeout=600)
        names.append(b.name)
        if r.returncode == 0:
            passed += len(listed)
    if not found:
        return "SKIP", f"no power-cut test case in {', '.join(p.name for p in bins)} yet (owner's work in progress)"
    return ("PASS" if passed == found else "FAIL"), f"{passed}/{found} power-cut test cases pass ({', '.join(names)})"


# ---- the watchdog rows ---------------------------------------------------------------------------

QEMU_CMD = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
            "-icount", "shift=0", "-semihosting-config", "enable=on,target=native", "-kernel"]
_wdt_cache = {}


def run_wdt_image(qemu_dir: Path):
    """Run the watchdog test image once (cached): (returncode, output lines) or (None, why skipped)."""
    if qemu_dir in _wdt_cache:
        return _wdt_cache[qemu_dir]
    elf = qemu_dir / "ibb-qemu-wdt.elf"
    if shutil.which(QEMU_CMD[0]) is None:
        res = (None, f"{QEMU_CMD[0]} not installed")
    elif not elf.exists():
        res = (None, f"no {elf.name} in {qemu_dir} (cmake --preset qemu-m4 && cmake --build --preset qemu-m4)")
    else:
        try:
            r = subprocess.run(QEMU_CMD + [str(elf)], capture_output=True, text=True, timeout=120)
            res = (r.returncode, [ln for ln in (r.stdout + r.stderr).splitlines() if ln.startswith("wdt:")])
        except subprocess.TimeoutExpired:
            res = (-1, ["wdt: timed out after 120 s (no reset?)"])
    _wdt_cache[qemu_dir] = res
    return res


def wdt_row(case: Case, qemu_dir: Path):
    rc, lines = run_wdt_image(qemu_dir)
    if rc is None:
        return "SKIP", lines
    def line(key):
        return next((ln[5:] for ln in lines if key in ln), None)
    if case.qemu == "reset":
        parts = [line("reset cause recorded"), line("status says") or line("status printed"),
                 line("records in flash after the reset")]
        txt = "; ".join(p for p in parts if p) or "no report (" + "; ".join(lines[-2:]) + ")"
        return ("PASS" if rc == 0 else "FAIL"), f"exit {rc}: {txt}"
    got = line("the event being measured")
    trig = line("second event triggered")
    if got is None:
        return "FAIL", f"exit {rc}: no report of the event in progress"
    kept = got.split(": ", 1)[-1]
    ok = kept.startswith("KEPT") and "NOT" not in kept and rc == 0
    return ("PASS" if ok else "FAIL"), f"{trig}; after the reset: {kept}"


# ---- the campaign --------------------------------------------------------------------------------

def flip_bytes(src: Path, dst: Path, n: int, seed: int) -> int:
    data = bytearray(src.read_bytes())
    rng = random.Random(seed)
    for _ in range(n):
        i = rng.randrange(ibblog.FILE_HDR_LEN + 300, len(data))
        data[i] ^= 1 << rng.randrange(8)
    dst.write_bytes(bytes(data))
    return n


def run_campaign(quick: bool, seed: int, work: Path, sim: Path, test_dir: Path, only=None,
                 qemu_dir: Path = ROOT / "build" / "qemu-m4") -> List[dict]:
    work.mkdir(parents=True, exist_ok=True)
    scen_spec = SCENARIOS_QUICK if quick else SCENARIOS_FULL
    chosen = [c for c in cases() if (c.quick or not quick) and (c.scenario is None or c.scenario in scen_spec)]
    if only:
        chosen = [c for c in chosen if any(o in c.name for o in only)]
    scens = {}
    rows = []
    for c in chosen:
        t_start = time.monotonic()
        if c.qemu:
            status, measured = wdt_row(c, qemu_dir)
            if c.name in KNOWN_GAPS and status != "SKIP":
                if status == "FAIL":
                    status, measured = "KNOWN", measured + f" [known: {KNOWN_GAPS[c.name]}]"
                else:
                    status, measured = "FAIL", measured + " [listed in KNOWN_GAPS but passes now: update the list]"
            rows.append(dict(fault=c.name, expected=c.expected, result=status, measured=measured,
                             command=" ".join(QEMU_CMD + [str(qemu_dir / "ibb-qemu-wdt.elf")])))
            _log(f"{c.name}: {status}")
            continue
        if c.scenario is None:
            status, measured = run_gtest_rows(c, test_dir)
            rows.append(dict(fault=c.name, expected=c.expected, result=status, measured=measured, command=
                             f"{test_dir}/tests/*{c.ctx['binary']}*_test --gtest_filter={c.gtest}"))
            continue
        if c.scenario not in scens:
            gen, minutes = scen_spec[c.scenario]
            sc = Scenario(c.scenario, gen, minutes)
            _log(f"scenario {gen}" + (f" --minutes {minutes:g}" if minutes else "") + f" --seed {seed}")
            generate(work, sc, seed)
            sc.base = replay(sim, sc.log, work / f"{sc.name}-base")
            scens[c.scenario] = sc
        sc = scens[c.scenario]
        ctx = dict(c.ctx)
        if "winf" in ctx:
            ctx["win"] = ctx["winf"](sc)
        if "Tf" in ctx:
            ctx["T"] = ctx["Tf"](sc)
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in c.name)
        log_path = sc.log
        cmd_parts = []
        try:
            if c.mutate:
                specs = c.mutate(sc)
                log_path = work / f"{safe}.ibb"
                logmutate.mutate_log(sc.log, log_path, [logmutate.parse_op(s) for s in specs])
                cmd_parts.append("logmutate " + " ".join(f"--op {s}" for s in specs))
            if "flip" in ctx:
                log_path = work / f"{safe}.ibb"
                ctx["flips"] = flip_bytes(sc.log, log_path, ctx["flip"], seed)
                cmd_parts.append(f"flip {ctx['flip']} bytes (seed {seed})")
            faults = c.faults(sc) if c.faults else []
            run = replay(sim, log_path, work / f"{safe}-out", faults)
            cmd_parts.append("ibb-sim replay " + " ".join(f"--fault {f}" for f in faults) if faults else "ibb-sim replay")
            ok, measured = c.check(sc, run, ctx)
            status = "PASS" if ok else "FAIL"
        except (CampaignError, logmutate.MutateError, ibbeval.InputError, KeyError, ValueError) as e:
            status, measured = "FAIL", f"could not run: {e}"
        if c.name in KNOWN_GAPS and not (quick and c.name in KNOWN_WHOLE_ONLY):
            if status == "FAIL":
                status = "KNOWN"
                measured += f" [known: {KNOWN_GAPS[c.name]}]"
            else:
                status, measured = "FAIL", measured + " [listed in KNOWN_GAPS but passes now: update the list]"
        rows.append(dict(fault=c.name, expected=c.expected, result=status, measured=measured,
                         scenario=f"{scen_spec[c.scenario][0]} seed {seed}" + (
                             f" {scen_spec[c.scenario][1]:g} min" if scen_spec[c.scenario][1] else ""),
                         command="; ".join(cmd_parts), wall_s=round(time.monotonic() - t_start, 2)))
        _log(f"{c.name}: {status}")
    return rows


def print_table(rows, out=sys.stdout, markdown=False):
    if markdown:
        print("| fault | expected | result |", file=out)
        print("|---|---|---|", file=out)
        for r in rows:
            cells = [str(r[k]).replace("|", "\\|") for k in ("fault", "expected", "measured")]
            print(f"| {cells[0]} | {cells[1]} | **{r['result']}**: {cells[2]} |", file=out)
        return
    w = max(len(r["fault"]) for r in rows)
    for r in rows:
        print(f"{r['fault']:<{w}} | {r['expected']}", file=out)
        print(f"{'':<{w}} | -> {r['result']}: {r['measured']}", file=out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="ibb-faults", description="Replay bench scenarios under each fault and check the firmware's behaviour.")
    ap.add_argument("--quick", action="store_true", help="CI size: crash-suite cut to 4 min, the main faults (~1 min)")
    ap.add_argument("--json", action="store_true", help="print the rows as a JSON array")
    ap.add_argument("--markdown", action="store_true", help="print the table as Markdown (docs/robustness.md)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--sim", type=Path, help="ibb-sim binary (default: $IBB_SIM, build/host-release, build/host)")
    ap.add_argument("--test-dir", type=Path, default=ROOT / "build" / "host",
                    help="host test build with the power-cut tests (default build/host)")
    ap.add_argument("--work", type=Path, default=ROOT / "build" / "faults", help="scratch directory (default build/faults)")
    ap.add_argument("--qemu-dir", type=Path, default=ROOT / "build" / "qemu-m4",
                    help="qemu-m4 build with ibb-qemu-wdt.elf for the watchdog rows (default build/qemu-m4)")
    ap.add_argument("--only", nargs="*", help="run only the rows whose name contains one of these")
    ap.add_argument("--list", action="store_true", help="list the rows and exit")
    a = ap.parse_args(argv)
    if a.list:
        for c in cases():
            print(f"{c.name:<38} {'quick' if c.quick else 'full '} {c.expected}")
        return 0
    try:
        sim = a.sim or default_sim()
        if not sim.exists():
            raise CampaignError(f"{sim}: no such ibb-sim binary")
        t0 = time.monotonic()
        rows = run_campaign(a.quick, a.seed, a.work, sim, a.test_dir, a.only, a.qemu_dir)
    except CampaignError as e:
        print(f"ibb-faults: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(rows, indent=1))
    else:
        print_table(rows, markdown=a.markdown)
        n = {k: sum(r["result"] == k for r in rows) for k in ("PASS", "FAIL", "KNOWN", "SKIP")}
        print(f"\n{len(rows)} rows: {n['PASS']} pass, {n['FAIL']} fail, {n['KNOWN']} known gaps, {n['SKIP']} skipped "
              f"({time.monotonic() - t0:.0f} s; {'--quick, ' if a.quick else ''}seed {a.seed})")
    return 1 if any(r["result"] == "FAIL" for r in rows) else 0
