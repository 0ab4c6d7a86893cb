"""Evaluate an ibb-sim replay against scenario truth.

Inputs (contracts in docs/outputs.md and docs/evaluation.md):
  RUN/track.csv, RUN/events.json       written by `ibb-sim replay`
  LOG.truth.csv                        200 Hz truth trajectory from the scenario generator
  LOG.events.csv                       truth events (collisions, nuisance and environment events)

Navigation: truth is linearly interpolated to each track epoch; the horizontal error is the local
east/north difference in metres (WGS-84 meridian and prime-vertical radii at the truth latitude and
height), the vertical error is h_est - h_truth, the speed error is speed_mps - |(vn, ve)|_truth.

Detection: each detected event (events.json t_s) is matched one-to-one to a truth collision within
the match window, closest pairs first.

The loaders are shared with report.py and plot.py. Every input problem raises InputError, which the
command line turns into one line `ibb-eval: FILE: line N: message` and exit status 2.
"""

import argparse
import csv
import json
import math
import os
import sys

import numpy as np

PROG = "ibb-eval"

# WGS-84
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)

TRACK_COLUMNS = ("t_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg",
                 "pitch_deg", "yaw_deg", "speed_mps", "sigma_h_m", "sigma_v_m", "state")
TRUTH_COLUMNS = ("t_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg",
                 "pitch_deg", "yaw_deg")
TRUTH_EVENT_COLUMNS = ("t_s", "kind", "delta_v_kmh", "direction", "duration_ms", "lat_deg",
                       "lon_deg", "note")
TRACK_STATES = ("NONE", "GNSS", "DR", "DEGRADED")
NAV_STATES = ("GNSS", "DR", "DEGRADED")  # states that carry a position

# Environments the scenario generator marks with KIND_start / KIND_end in the events truth.
# Tunnels and indoor car parks have no GNSS fix: they are the outages. The markers are environment,
# never the cause of a false alarm.
ENV_KINDS = ("tunnel", "indoor", "canyon", "viaduct")
OUTAGE_KINDS = ("tunnel", "indoor")
INTERVAL_KINDS = tuple("%s_%s" % (k, e) for k in ENV_KINDS for e in ("start", "end"))

# Fraction of a 2-D circular Gaussian inside k sigma (Rayleigh CDF): 1 - exp(-k^2 / 2).
# sigma_h_m is the horizontal DRMS (docs/outputs.md): for a circular 2-D Gaussian, P(r <= k DRMS) =
# 1 - exp(-k^2).
EXPECTED_WITHIN_1SIGMA = 1.0 - math.exp(-1.0)   # 0.6321
EXPECTED_WITHIN_2SIGMA = 1.0 - math.exp(-4.0)   # 0.9817

# UN Regulation 144 horizontal position accuracy at 95 %.
R144_OPEN_SKY_LIMIT_M = 15.0
R144_URBAN_CANYON_LIMIT_M = 40.0


class InputError(Exception):
    """A missing or malformed input: str() is 'FILE: line N: message' (or 'FILE: message')."""

    def __init__(self, path, message, line=None):
        self.path = path
        self.line = line
        self.message = message
        where = "%s: line %d: " % (path, line) if line is not None else "%s: " % path
        super().__init__(where + message)


# --------------------------------------------------------------------------------------------
# Loading


def _open_text(path):
    if not os.path.exists(path):
        raise InputError(path, "no such file")
    if os.path.isdir(path):
        raise InputError(path, "is a directory, expected a file")
    try:
        with open(path, "r", encoding="utf-8", newline="") as f:
            return f.read()
    except UnicodeDecodeError as e:
        raise InputError(path, "not UTF-8 text (byte %d)" % e.start)
    except OSError as e:
        raise InputError(path, "cannot read: %s" % (e.strerror or e))


def _read_csv(path, required):
    """Return (header, [(line_no, {col: text})]) with the header checked for the required columns."""
    text = _open_text(path)
    rows = []
    reader = csv.reader(text.splitlines())
    header = None
    for line_no, fields in enumerate(reader, start=1):
        if not fields or all(not f.strip() for f in fields):
            continue
        if header is None:
            header = [f.strip() for f in fields]
            missing = [c for c in required if c not in header]
            if missing:
                raise InputError(path, "header lacks column(s) %s" % ", ".join(missing), line_no)
            continue
        if len(fields) != len(header):
            raise InputError(path, "%d fields, header has %d" % (len(fields), len(header)), line_no)
        rows.append((line_no, dict(zip(header, (f.strip() for f in fields)))))
    if header is None:
        raise InputError(path, "empty file (no header line)")
    if not text.endswith(("\n", "\r")):
        # every writer of these files ends each line: a last line without one was cut short
        raise InputError(path, "no line end after the last line (truncated file?)", rows[-1][0] if rows else 1)
    return header, rows


def _num(path, line_no, row, col, allow_empty=False):
    text = row[col]
    if text == "":
        if allow_empty:
            return math.nan
        raise InputError(path, "empty %s" % col, line_no)
    try:
        v = float(text)
    except ValueError:
        raise InputError(path, "%s is not a number: %r" % (col, text), line_no)
    if not math.isfinite(v):
        raise InputError(path, "%s is not finite: %r" % (col, text), line_no)
    return v


def _check_increasing(path, lines, t):
    for i in range(1, len(t)):
        if not t[i] > t[i - 1]:
            raise InputError(path, "t_s %.6f does not increase (previous %.6f)" % (t[i], t[i - 1]),
                             lines[i])


def load_track(path):
    """track.csv -> dict of numpy arrays (NaN where a NONE row has no position) and 'state' list."""
    _, rows = _read_csv(path, TRACK_COLUMNS)
    cols = {c: [] for c in TRACK_COLUMNS if c != "state"}
    states, lines = [], []
    for line_no, row in rows:
        state = row["state"]
        if state not in TRACK_STATES:
            raise InputError(path, "unknown state %r (expected %s)" % (state, ", ".join(TRACK_STATES)),
                             line_no)
        for c in cols:
            # NONE rows have empty position fields; any field but t_s may be empty there.
            empty_ok = c != "t_s" and (state == "NONE" or c in ("sigma_h_m", "sigma_v_m", "speed_mps",
                                                                 "roll_deg", "pitch_deg", "yaw_deg",
                                                                 "vn_mps", "ve_mps", "vd_mps"))
            cols[c].append(_num(path, line_no, row, c, allow_empty=empty_ok))
        if state != "NONE":
            for c in ("lat_deg", "lon_deg", "h_m"):
                if math.isnan(cols[c][-1]):
                    raise InputError(path, "state %s without %s" % (state, c), line_no)
            for c, lim in (("lat_deg", 90.0), ("lon_deg", 180.0)):
                if abs(cols[c][-1]) > lim:
                    raise InputError(path, "%s %r out of range" % (c, cols[c][-1]), line_no)
        states.append(state)
        lines.append(line_no)
    out = {c: np.asarray(v, dtype=float) for c, v in cols.items()}
    _check_increasing(path, lines, out["t_s"])
    out["state"] = states
    out["line"] = lines
    out["path"] = path
    return out


def _fast_numeric_csv(path, required):
    """All-numeric CSV in one numpy conversion (an hour of 200 Hz truth is 720k rows); None when
    anything looks wrong, so the careful row-by-row reader can name the bad line."""
    try:
        with open(path, "rb") as fb:
            if fb.seek(0, os.SEEK_END) == 0:
                return None
            fb.seek(-1, os.SEEK_END)
            if fb.read(1) not in (b"\n", b"\r"):
                return None   # cut short: the careful reader names it
        with open(path, "r", encoding="utf-8", newline="") as f:
            first = f.readline()
            if '"' in first:
                return None
            header = [c.strip() for c in first.split(",")]
            if any(c not in header for c in required):
                return None
            a = np.loadtxt(f, delimiter=",", dtype=float, ndmin=2, comments=None)
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if a.shape[0] < 2 or a.shape[1] != len(header) or not np.all(np.isfinite(a)):
        return None
    t = a[:, header.index("t_s")]
    if not np.all(np.diff(t) > 0):
        return None
    return {c: a[:, header.index(c)].copy() for c in required}


def load_truth(path):
    """LOG.truth.csv -> dict of numpy arrays, at least two rows, strictly increasing t_s."""
    fast = _fast_numeric_csv(path, TRUTH_COLUMNS)
    if fast is not None and np.all(np.abs(fast["lat_deg"]) <= 90.0):
        fast["path"] = path
        return fast
    _, rows = _read_csv(path, TRUTH_COLUMNS)
    cols = {c: [] for c in TRUTH_COLUMNS}
    lines = []
    for line_no, row in rows:
        for c in TRUTH_COLUMNS:
            cols[c].append(_num(path, line_no, row, c))
        if not -90.0 <= cols["lat_deg"][-1] <= 90.0:
            raise InputError(path, "lat_deg %r out of range" % cols["lat_deg"][-1], line_no)
        lines.append(line_no)
    if len(lines) < 2:
        raise InputError(path, "needs at least 2 data rows, has %d" % len(lines))
    out = {c: np.asarray(v, dtype=float) for c, v in cols.items()}
    _check_increasing(path, lines, out["t_s"])
    out["path"] = path
    return out


def load_truth_events(path):
    """LOG.events.csv -> list of dicts (t_s float; delta_v_kmh, duration_ms, lat/lon float or None)."""
    _, rows = _read_csv(path, TRUTH_EVENT_COLUMNS)
    out = []
    for line_no, row in rows:
        kind = row["kind"]
        if not kind:
            raise InputError(path, "empty kind", line_no)
        ev = {"t_s": _num(path, line_no, row, "t_s"), "kind": kind, "direction": row["direction"],
              "note": row["note"], "line": line_no}
        for c in ("delta_v_kmh", "duration_ms", "lat_deg", "lon_deg"):
            v = _num(path, line_no, row, c, allow_empty=True)
            ev[c] = None if math.isnan(v) else v
        out.append(ev)
    out.sort(key=lambda e: e["t_s"])
    return out


_EVENT_NUMBERS = ("t_s", "trigger_t_s", "end_t_s", "lat_deg", "lon_deg", "h_m", "sigma_h_m",
                  "speed_kmh", "heading_deg", "delta_v_kmh", "delta_v_lon_kmh", "delta_v_lat_kmh",
                  "max_delta_v_ms", "clipped_samples", "event_no", "crash_no", "since_prev_s")


def load_events(path):
    """events.json -> list of event dicts, checked: t_s required, numeric fields numeric or null."""
    text = _open_text(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(path, "invalid JSON: %s (column %d)" % (e.msg, e.colno), e.lineno)
    if not isinstance(data, list):
        raise InputError(path, "expected a JSON array of events, got %s" % type(data).__name__)
    for i, ev in enumerate(data):
        label = "event index %d" % i
        if not isinstance(ev, dict):
            raise InputError(path, "%s: expected an object, got %s" % (label, type(ev).__name__))
        if "t_s" not in ev:
            raise InputError(path, "%s: missing t_s" % label)
        for k in _EVENT_NUMBERS:
            v = ev.get(k)
            if v is None:
                if k == "t_s":
                    raise InputError(path, "%s: t_s is null" % label)
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(path, "%s: %s is not a number: %r" % (label, k, v))
        for k, lim in (("lat_deg", 90.0), ("lon_deg", 180.0)):
            if ev.get(k) is not None and abs(ev[k]) > lim:
                raise InputError(path, "%s: %s %r out of range" % (label, k, ev[k]))
        for k in ("pulse_lon_kmh", "pulse_lat_kmh"):
            v = ev.get(k)
            if v is not None and (not isinstance(v, list) or
                                  any(x is not None and (isinstance(x, bool) or
                                                         not isinstance(x, (int, float)))
                                      for x in v)):
                raise InputError(path, "%s: %s is not an array of numbers or nulls" % (label, k))
        for k in ("nav_state", "utc", "trigger"):
            v = ev.get(k)
            if v is not None and not isinstance(v, str):
                raise InputError(path, "%s: %s is not a string: %r" % (label, k, v))
    return data


def run_paths(run_dir):
    if not os.path.isdir(run_dir):
        raise InputError(run_dir, "no such run directory")
    return os.path.join(run_dir, "track.csv"), os.path.join(run_dir, "events.json")


# --------------------------------------------------------------------------------------------
# Geometry and statistics


def radii(lat_deg, h_m=0.0):
    """(meridian M + h, prime vertical N + h) in metres at geodetic latitude lat_deg (WGS-84)."""
    s = np.sin(np.radians(lat_deg))
    w = np.sqrt(1.0 - WGS84_E2 * s * s)
    m = WGS84_A * (1.0 - WGS84_E2) / (w ** 3)
    n = WGS84_A / w
    return m + h_m, n + h_m


def enu_offset(lat_deg, lon_deg, ref_lat_deg, ref_lon_deg, ref_h_m=0.0):
    """East, north metres of (lat, lon) from the reference, small-offset local tangent plane."""
    rm, rn = radii(ref_lat_deg, ref_h_m)
    dlat = np.radians(np.asarray(lat_deg, dtype=float) - ref_lat_deg)
    dlon = np.radians(np.asarray(lon_deg, dtype=float) - ref_lon_deg)
    north = dlat * rm
    east = dlon * rn * np.cos(np.radians(ref_lat_deg))
    return east, north


def horizontal_distance(lat_deg, lon_deg, ref_lat_deg, ref_lon_deg, ref_h_m=0.0):
    e, n = enu_offset(lat_deg, lon_deg, ref_lat_deg, ref_lon_deg, ref_h_m)
    return np.hypot(e, n)


def _f(x):
    return None if x is None or not math.isfinite(x) else float(x)


def error_stats(err):
    """RMS, signed mean (bias) and percentiles of |err| (numpy linear interpolation)."""
    err = np.asarray(err, dtype=float)
    err = err[np.isfinite(err)]
    if err.size == 0:
        return {"n": 0, "rms": None, "mean": None, "p50": None, "p95": None, "max": None}
    a = np.abs(err)
    return {"n": int(err.size), "rms": _f(np.sqrt(np.mean(err * err))), "mean": _f(np.mean(err)),
            "p50": _f(np.percentile(a, 50)), "p95": _f(np.percentile(a, 95)), "max": _f(np.max(a))}


def signed_stats(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0, "mean": None, "min": None, "p50": None, "p95": None, "max": None}
    return {"n": int(x.size), "mean": _f(np.mean(x)), "min": _f(np.min(x)),
            "p50": _f(np.percentile(x, 50)), "p95": _f(np.percentile(x, 95)), "max": _f(np.max(x))}


def interp_truth(truth, t):
    """Truth columns linearly interpolated at times t (NaN outside the truth time span)."""
    t = np.asarray(t, dtype=float)
    inside = (t >= truth["t_s"][0]) & (t <= truth["t_s"][-1])
    out = {}
    for c in ("lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps"):
        v = np.interp(t, truth["t_s"], truth[c])
        out[c] = np.where(inside, v, np.nan)
    out["inside"] = inside
    return out


def intervals(truth_events, start_kind, end_kind, t_end):
    """[(start, end, closed)] from start/end markers in time order; an unclosed start runs to t_end."""
    out = []
    open_t = None
    for ev in truth_events:
        if ev["kind"] == start_kind:
            if open_t is None:
                open_t = ev["t_s"]
        elif ev["kind"] == end_kind and open_t is not None:
            out.append((open_t, ev["t_s"], True))
            open_t = None
    if open_t is not None:
        out.append((open_t, max(open_t, t_end), False))
    return out


def _in_intervals(t, ivs):
    mask = np.zeros(np.shape(t), dtype=bool)
    for a, b, _ in ivs:
        mask |= (t >= a) & (t <= b)
    return mask


# --------------------------------------------------------------------------------------------
# Evaluation


def nav_errors(track, truth):
    """Per-epoch errors: dict of arrays over all track rows (NaN where not comparable)."""
    tr = interp_truth(truth, track["t_s"])
    has_pos = np.array([s != "NONE" for s in track["state"]], dtype=bool)
    ok = has_pos & tr["inside"]
    e, n = enu_offset(np.where(ok, track["lat_deg"], 0.0), np.where(ok, track["lon_deg"], 0.0),
                      np.where(ok, tr["lat_deg"], 0.0), np.where(ok, tr["lon_deg"], 0.0),
                      np.where(ok, tr["h_m"], 0.0))
    nan = np.full(len(track["t_s"]), np.nan)
    h_err = np.where(ok, np.hypot(e, n), nan)
    v_err = np.where(ok, track["h_m"] - tr["h_m"], nan)
    s_err = np.where(ok, track["speed_mps"] - np.hypot(tr["vn_mps"], tr["ve_mps"]), nan)
    return {"t_s": track["t_s"], "east_m": np.where(ok, e, nan), "north_m": np.where(ok, n, nan),
            "horizontal_m": h_err, "vertical_m": v_err, "speed_mps": s_err, "compared": ok,
            "has_position": has_pos, "inside_truth": tr["inside"]}


def evaluate_navigation(track, truth, truth_events):
    errs = nav_errors(track, truth)
    ok = errs["compared"]
    states = np.array(track["state"], dtype=object)
    t = track["t_s"]
    res = {
        "epochs": int(len(t)),
        "epochs_with_position": int(np.sum(errs["has_position"])),
        "epochs_compared": int(np.sum(ok)),
        "epochs_outside_truth": int(np.sum(errs["has_position"] & ~errs["inside_truth"])),
        "state_epochs": {s: int(np.sum(states == s)) for s in TRACK_STATES},
        "horizontal_m": error_stats(errs["horizontal_m"][ok]),
        "vertical_m": error_stats(errs["vertical_m"][ok]),
        "speed_mps": error_stats(errs["speed_mps"][ok]),
        "by_state": {},
    }
    for s in NAV_STATES:
        m = ok & (states == s)
        res["by_state"][s] = {"epochs": int(np.sum(m)),
                              "horizontal_m": error_stats(errs["horizontal_m"][m]),
                              "vertical_m": error_stats(errs["vertical_m"][m]),
                              "speed_mps": error_stats(errs["speed_mps"][m])}

    t_end = float(max(t[-1] if len(t) else 0.0, truth["t_s"][-1]))
    env = {k: intervals(truth_events, k + "_start", k + "_end", t_end) for k in ENV_KINDS}
    canyons = env["canyon"]
    outages = []
    for kind, a, b, closed in sorted((k, a, b, c) for k in OUTAGE_KINDS for a, b, c in env[k]):
        m = ok & (t >= a) & (t <= b)
        he = errs["horizontal_m"][m]
        outages.append({"kind": kind, "start_t_s": a, "end_t_s": b, "duration_s": b - a, "closed": closed,
                        "epochs": int(np.sum(m)),
                        "max_horizontal_m": _f(np.max(he)) if he.size else None,
                        "states": {s: int(np.sum(m & (states == s))) for s in NAV_STATES}})
    outages.sort(key=lambda o: o["start_t_s"])
    res["outages"] = outages

    sig = track["sigma_h_m"]
    mc = ok & np.isfinite(sig)
    n_c = int(np.sum(mc))
    he, sg = errs["horizontal_m"][mc], sig[mc]
    res["consistency"] = {
        "epochs": n_c,
        "within_1sigma_fraction": _f(np.mean(he <= sg)) if n_c else None,
        "expected_1sigma_fraction": EXPECTED_WITHIN_1SIGMA,
        "within_2sigma_fraction": _f(np.mean(he <= 2.0 * sg)) if n_c else None,
        "expected_2sigma_fraction": EXPECTED_WITHIN_2SIGMA,
    }

    # Open sky: outside every marked environment (tunnel, indoor, canyon, viaduct).
    in_any = _in_intervals(t, [iv for k in ENV_KINDS for iv in env[k]])
    in_tunnel = _in_intervals(t, [iv for k in OUTAGE_KINDS for iv in env[k]])
    in_canyon = _in_intervals(t, canyons)
    open_m = ok & ~in_any
    r144 = {"open_sky": _r144(errs["horizontal_m"][open_m], R144_OPEN_SKY_LIMIT_M),
            "urban_canyon": None,
            "canyon_segments": len(canyons)}
    if canyons:
        r144["urban_canyon"] = _r144(errs["horizontal_m"][ok & in_canyon & ~in_tunnel],
                                     R144_URBAN_CANYON_LIMIT_M)
    res["un_r144"] = r144
    return res, errs


def _r144(h_err, limit):
    h_err = h_err[np.isfinite(h_err)]
    p95 = _f(np.percentile(h_err, 95)) if h_err.size else None
    return {"epochs": int(h_err.size), "p95_horizontal_m": p95, "limit_m": limit,
            "pass": None if p95 is None else bool(p95 <= limit)}


# Below the Part 563 time-zero threshold a component carries no direction.
DIRECTION_MIN_KMH = 0.8
OBLIQUE_RATIO = 0.5
# Truth `direction` words of the scenario generator -> the primary impact word.
TRUTH_DIRECTION_WORDS = {"front": "frontal", "frontal": "frontal", "rear": "rear", "left": "left side",
                         "right": "right side"}


def impact_direction(dv_lon_kmh, dv_lat_kmh):
    """Words for the impact side from the signed cumulative delta-V components (km/h).

    Vehicle frame x forward, y right: the delta-V points away from the blow, so negative
    longitudinal = frontal, positive = rear, positive lateral (pushed right) = left side, negative =
    right side. The smaller component is named too (oblique) when it is at least half the larger."""
    lon = 0.0 if dv_lon_kmh is None else float(dv_lon_kmh)
    lat = 0.0 if dv_lat_kmh is None else float(dv_lat_kmh)
    if dv_lon_kmh is None and dv_lat_kmh is None:
        return "unknown"
    lon_word = "frontal" if lon < 0 else "rear"
    lat_word = "left side" if lat > 0 else "right side"
    if max(abs(lon), abs(lat)) < DIRECTION_MIN_KMH:
        return "undetermined"
    if abs(lon) >= abs(lat):
        major, minor, minor_v, major_v = lon_word, lat_word, abs(lat), abs(lon)
    else:
        major, minor, minor_v, major_v = lat_word, lon_word, abs(lon), abs(lat)
    if minor_v >= OBLIQUE_RATIO * major_v and minor_v >= DIRECTION_MIN_KMH:
        return "%s and %s (oblique)" % (major, minor)
    return major


def impact_agrees(words, truth_direction):
    """True/False: the primary impact word matches the truth direction; None when either is unknown."""
    want = TRUTH_DIRECTION_WORDS.get((truth_direction or "").strip().lower())
    if want is None or words in ("unknown", "undetermined"):
        return None
    return words.split(" and ")[0] == want


def match_events(detected_t, truth_t, window_s):
    """One-to-one matching, closest |dt| first. Returns {detected index: truth index}."""
    pairs = []
    for i, td in enumerate(detected_t):
        for j, tt in enumerate(truth_t):
            dt = abs(td - tt)
            if dt <= window_s:
                pairs.append((dt, i, j))
    pairs.sort()
    used_d, used_t, out = set(), set(), {}
    for _, i, j in pairs:
        if i in used_d or j in used_t:
            continue
        used_d.add(i)
        used_t.add(j)
        out[i] = j
    return out


def _truth_position(truth, t):
    tr = interp_truth(truth, [t])
    if not tr["inside"][0]:
        return None
    return float(tr["lat_deg"][0]), float(tr["lon_deg"][0]), float(tr["h_m"][0])


def evaluate_detection(events, truth_events, truth, window_s):
    collisions = [e for e in truth_events if e["kind"] == "collision"]
    nuisance = [e for e in truth_events if e["kind"] != "collision" and e["kind"] not in INTERVAL_KINDS]
    det_t = [float(e["t_s"]) for e in events]
    m = match_events(det_t, [c["t_s"] for c in collisions], window_s)
    matched_truth = set(m.values())

    matches, false_alarms = [], []
    for i, ev in enumerate(events):
        if i in m:
            c = collisions[m[i]]
            lat_err = None
            pos = _truth_position(truth, c["t_s"])
            if pos is not None and ev.get("lat_deg") is not None and ev.get("lon_deg") is not None:
                lat_err = float(horizontal_distance(ev["lat_deg"], ev["lon_deg"], pos[0], pos[1], pos[2]))
            dv, tdv = ev.get("delta_v_kmh"), c["delta_v_kmh"]
            trig = ev.get("trigger_t_s")
            matches.append({
                "event_no": ev.get("event_no", i + 1), "t_s": float(ev["t_s"]), "truth_t_s": c["t_s"],
                "latency_s": float(ev["t_s"]) - c["t_s"],
                "trigger_latency_s": None if trig is None else float(trig) - c["t_s"],
                "position_error_m": lat_err, "sigma_h_m": ev.get("sigma_h_m"),
                "nav_state": ev.get("nav_state"),
                "delta_v_kmh": dv, "truth_delta_v_kmh": tdv,
                "delta_v_error_kmh": None if dv is None or tdv is None else dv - tdv,
                "truth_direction": c["direction"],
                "impact": impact_direction(ev.get("delta_v_lon_kmh"), ev.get("delta_v_lat_kmh")),
            })
            matches[-1]["impact_agrees"] = impact_agrees(matches[-1]["impact"], c["direction"])
        else:
            near = None
            if nuisance:
                near = min(nuisance, key=lambda e: abs(e["t_s"] - ev["t_s"]))
            near_c = min(collisions, key=lambda e: abs(e["t_s"] - ev["t_s"])) if collisions else None
            false_alarms.append({
                "event_no": ev.get("event_no", i + 1), "t_s": float(ev["t_s"]),
                "delta_v_kmh": ev.get("delta_v_kmh"),
                "nearest_nuisance_kind": near["kind"] if near else None,
                "nearest_nuisance_t_s": near["t_s"] if near else None,
                "nearest_nuisance_dt_s": float(ev["t_s"]) - near["t_s"] if near else None,
                "nearest_collision_dt_s": float(ev["t_s"]) - near_c["t_s"] if near_c else None,
            })
    missed = [{"t_s": c["t_s"], "delta_v_kmh": c["delta_v_kmh"], "direction": c["direction"]}
              for j, c in enumerate(collisions) if j not in matched_truth]
    drive_s = float(truth["t_s"][-1] - truth["t_s"][0])
    n_fa = len(false_alarms)
    return {
        "match_window_s": window_s,
        "truth_collisions": len(collisions),
        "detected_events": len(events),
        "true_positives": len(matches),
        "missed": len(missed),
        "false_alarms": n_fa,
        "detection_rate": (len(matches) / len(collisions)) if collisions else None,
        "drive_hours": drive_s / 3600.0,
        "false_alarms_per_hour": (n_fa / (drive_s / 3600.0)) if drive_s > 0 else None,
        "latency_s": signed_stats([x["latency_s"] for x in matches]),
        "trigger_latency_s": signed_stats([x["trigger_latency_s"] for x in matches
                                           if x["trigger_latency_s"] is not None]),
        "position_error_m": error_stats([x["position_error_m"] for x in matches
                                         if x["position_error_m"] is not None]),
        "delta_v_error_kmh": error_stats([x["delta_v_error_kmh"] for x in matches
                                          if x["delta_v_error_kmh"] is not None]),
        "impact_agreement": _agreement([x["impact_agrees"] for x in matches]),
        "matches": matches,
        "missed_collisions": missed,
        "false_alarm_events": false_alarms,
    }


def _agreement(flags):
    known = [f for f in flags if f is not None]
    return {"n": len(known), "agree": sum(1 for f in known if f),
            "fraction": (sum(1 for f in known if f) / len(known)) if known else None}


def evaluate(run_dir, truth_path, events_truth_path=None, window_s=1.0):
    track_path, events_path = run_paths(run_dir)
    track = load_track(track_path)
    events = load_events(events_path)
    truth = load_truth(truth_path)
    truth_events = load_truth_events(events_truth_path) if events_truth_path else []
    nav, _ = evaluate_navigation(track, truth, truth_events)
    det = evaluate_detection(events, truth_events, truth, window_s) if events_truth_path else None
    return {"run": run_dir, "truth": truth_path, "events_truth": events_truth_path,
            "navigation": nav, "detection": det}


# --------------------------------------------------------------------------------------------
# Text output


def _n(x, fmt="%.2f"):
    return "-" if x is None else fmt % x


def _stat_row(label, s, unit):
    return "  %-22s %6d %9s %9s %9s %9s %9s  %s" % (label, s["n"], _n(s["rms"]), _n(s["mean"]),
                                                    _n(s["p50"]), _n(s["p95"]), _n(s["max"]), unit)


def format_text(res):
    out = []
    nav = res["navigation"]
    out.append("Navigation (%d epochs, %d with a position, %d compared with truth, %d outside truth)"
               % (nav["epochs"], nav["epochs_with_position"], nav["epochs_compared"],
                  nav["epochs_outside_truth"]))
    out.append("  %-22s %6s %9s %9s %9s %9s %9s" % ("", "n", "rms", "mean", "p50", "p95", "max"))
    out.append(_stat_row("horizontal", nav["horizontal_m"], "m"))
    out.append(_stat_row("vertical", nav["vertical_m"], "m"))
    out.append(_stat_row("speed", nav["speed_mps"], "m/s"))
    for s in NAV_STATES:
        b = nav["by_state"][s]
        if b["epochs"]:
            out.append(_stat_row("horizontal %s" % s, b["horizontal_m"], "m"))
    out.append("  (p50/p95/max of |error|; mean is the signed bias)")
    if nav["outages"]:
        out.append("GNSS outages (tunnel, indoor)")
        for i, o in enumerate(nav["outages"], 1):
            out.append("  %d: %s %.1f .. %.1f s, %.1f s%s, %d epochs, max horizontal error %s m"
                       % (i, o["kind"], o["start_t_s"], o["end_t_s"], o["duration_s"],
                          "" if o["closed"] else " (no %s_end)" % o["kind"], o["epochs"],
                          _n(o["max_horizontal_m"])))
    c = nav["consistency"]
    out.append("Consistency (%d epochs with sigma_h_m): within 1 sigma %s (expected %.3f), "
               "within 2 sigma %s (expected %.3f for a calibrated 2-D Gaussian)"
               % (c["epochs"], _n(c["within_1sigma_fraction"], "%.3f"), c["expected_1sigma_fraction"],
                  _n(c["within_2sigma_fraction"], "%.3f"), c["expected_2sigma_fraction"]))
    r = nav["un_r144"]
    for key, label in (("open_sky", "open sky"), ("urban_canyon", "urban canyon")):
        seg = r[key]
        if seg is None:
            out.append("UN R144 %s: not marked in the events truth, skipped" % label)
            continue
        verdict = "-" if seg["pass"] is None else ("pass" if seg["pass"] else "FAIL")
        out.append("UN R144 %s: p95 horizontal %s m over %d epochs, limit %.0f m: %s"
                   % (label, _n(seg["p95_horizontal_m"]), seg["epochs"], seg["limit_m"], verdict))
    det = res["detection"]
    if det is None:
        out.append("Detection: no events truth given, skipped")
        return "\n".join(out) + "\n"
    out.append("Detection (match window %.2f s)" % det["match_window_s"])
    out.append("  truth collisions %d, detected %d, true positives %d, missed %d, false alarms %d"
               % (det["truth_collisions"], det["detected_events"], det["true_positives"],
                  det["missed"], det["false_alarms"]))
    out.append("  detection rate %s, false alarms per hour %s (%.3f h of truth)"
               % (_n(det["detection_rate"], "%.3f"), _n(det["false_alarms_per_hour"], "%.2f"),
                  det["drive_hours"]))
    la, tl = det["latency_s"], det["trigger_latency_s"]
    out.append("  time-zero latency s: mean %s min %s p95 %s max %s; trigger latency s: mean %s max %s"
               % (_n(la["mean"], "%.3f"), _n(la["min"], "%.3f"), _n(la["p95"], "%.3f"),
                  _n(la["max"], "%.3f"), _n(tl["mean"], "%.3f"), _n(tl["max"], "%.3f")))
    if det["matches"]:
        out.append("  %5s %10s %10s %8s %8s %8s %8s %8s %6s" % ("event", "t_s", "truth_t_s", "lat_s",
                                                              "pos_m", "dv_kmh", "true_dv", "dv_err",
                                                              "state"))
        for x in det["matches"]:
            out.append("  %5s %10.3f %10.3f %8.3f %8s %8s %8s %8s %6s"
                       % (x["event_no"], x["t_s"], x["truth_t_s"], x["latency_s"],
                          _n(x["position_error_m"]), _n(x["delta_v_kmh"], "%.1f"),
                          _n(x["truth_delta_v_kmh"], "%.1f"), _n(x["delta_v_error_kmh"], "%+.1f"),
                          x["nav_state"] or "-"))
    ia = det["impact_agreement"]
    if ia["n"]:
        out.append("  impact side agrees with the truth direction: %d of %d" % (ia["agree"], ia["n"]))
    for x in det["missed_collisions"]:
        out.append("  missed collision at %.3f s (delta-V %s km/h, %s)"
                   % (x["t_s"], _n(x["delta_v_kmh"], "%.1f"), x["direction"] or "direction unknown"))
    for x in det["false_alarm_events"]:
        near = ("nearest nuisance %s at %+.3f s" % (x["nearest_nuisance_kind"], x["nearest_nuisance_dt_s"])
                if x["nearest_nuisance_kind"] else "no nuisance event in the truth")
        out.append("  false alarm: event %s at %.3f s, %s" % (x["event_no"], x["t_s"], near))
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(prog=PROG, description="Evaluate an ibb-sim replay against truth.")
    ap.add_argument("--run", required=True, metavar="DIR", help="ibb-sim output directory")
    ap.add_argument("--truth", required=True, metavar="LOG.truth.csv")
    ap.add_argument("--events-truth", metavar="LOG.events.csv",
                    help="truth events; without it detection and outages are skipped")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--match-window-s", type=float, default=1.0, metavar="S")
    args = ap.parse_args(argv)
    if not (args.match_window_s >= 0.0 and math.isfinite(args.match_window_s)):
        print("%s: --match-window-s must be a finite number >= 0" % PROG, file=sys.stderr)
        return 2
    try:
        res = evaluate(args.run, args.truth, args.events_truth, args.match_window_s)
    except InputError as e:
        print("%s: %s" % (PROG, e), file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res, indent=1, allow_nan=False))
    else:
        sys.stdout.write(format_text(res))
    return 0
