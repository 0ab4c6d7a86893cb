"""Plots of an ibb-sim replay: track.png, errors.png and a self-contained map.html.

track.png   east/north metres around the first estimated position (the first truth point when the
            track has none): estimated track coloured by navigation state, truth in grey, detected
            events as numbered red stars, truth collisions as black circles.
errors.png  horizontal error against truth and the 2-sigma bound over time, GNSS outages
            (tunnel and indoor intervals from the events truth) shaded grey, urban canyons yellow,
            viaducts blue. Without truth only 2 sigma.
map.html    one HTML file with an inline SVG of the same east/north picture and a table of the
            events' lat/lon. It references nothing outside itself (no tile server, no script).
events.png  only when the run has events and its summary.json names a readable log: for each event
            (at most 6), around time zero, the acceleration norm with the pre-event mean removed
            (the paper's 3.7 m/s^2 line), the curvature |z rate| / speed in deg/m (the paper's 15,
            docs/collision.md) and the recorded cumulative delta-V 0-250 ms with the trigger
            threshold: the paper's Figures 16-18 per event.
"""

import argparse
import html
import math
import os
import sys

import numpy as np

from ibb import eval as ev_mod
from ibb.eval import InputError

PROG = "ibb-plot"

STATE_COLOURS = {"GNSS": "#1f77b4", "DR": "#ff7f0e", "DEGRADED": "#d62728"}
TRUTH_COLOUR = "#888888"
MAX_TRUTH_POINTS = 5000


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _origin(track, truth):
    have = [i for i, s in enumerate(track["state"]) if s != "NONE"]
    if have:
        i = have[0]
        return float(track["lat_deg"][i]), float(track["lon_deg"][i])
    if truth is not None:
        return float(truth["lat_deg"][0]), float(truth["lon_deg"][0])
    return None


def _state_runs(states):
    """[(state, start, stop)] runs of equal state (stop exclusive), NONE runs left out."""
    runs = []
    start = 0
    for i in range(1, len(states) + 1):
        if i == len(states) or states[i] != states[start]:
            if states[start] != "NONE":
                runs.append((states[start], start, i))
            start = i
    return runs


def _geometry(track, events, truth, truth_events):
    origin = _origin(track, truth)
    g = {"origin": origin, "track": None, "truth": None, "events": [], "collisions": []}
    if origin is None:
        return g
    lat0, lon0 = origin
    e, n = ev_mod.enu_offset(np.nan_to_num(track["lat_deg"], nan=lat0),
                             np.nan_to_num(track["lon_deg"], nan=lon0), lat0, lon0)
    g["track"] = (e, n)
    if truth is not None:
        # 200 Hz truth: keep at most MAX_TRUTH_POINTS (plus the last) for the picture.
        step = max(1, int(math.ceil(len(truth["t_s"]) / float(MAX_TRUTH_POINTS))))
        idx = np.unique(np.append(np.arange(0, len(truth["t_s"]), step), len(truth["t_s"]) - 1))
        g["truth"] = ev_mod.enu_offset(truth["lat_deg"][idx], truth["lon_deg"][idx], lat0, lon0)
    for i, ev in enumerate(events):
        if ev.get("lat_deg") is None or ev.get("lon_deg") is None:
            continue
        x, y = ev_mod.enu_offset(ev["lat_deg"], ev["lon_deg"], lat0, lon0)
        g["events"].append((ev.get("event_no", i + 1), float(x), float(y)))
    if truth is not None:
        for c in truth_events or []:
            if c["kind"] != "collision":
                continue
            tr = ev_mod.interp_truth(truth, [c["t_s"]])
            if not tr["inside"][0]:
                continue
            x, y = ev_mod.enu_offset(tr["lat_deg"][0], tr["lon_deg"][0], lat0, lon0)
            g["collisions"].append((c["t_s"], float(x), float(y)))
    return g


def plot_track(path, track, events, truth, truth_events):
    plt = _pyplot()
    g = _geometry(track, events, truth, truth_events)
    fig, ax = plt.subplots(figsize=(8, 7))
    if g["origin"] is None:
        ax.text(0.5, 0.5, "no position in the track", ha="center", va="center", transform=ax.transAxes)
    else:
        if g["truth"] is not None:
            ax.plot(g["truth"][0], g["truth"][1], color=TRUTH_COLOUR, lw=2.5, alpha=0.6, label="truth")
        e, n = g["track"]
        labelled = set()
        for state, a, b in _state_runs(track["state"]):
            lab = None if state in labelled else state
            labelled.add(state)
            # Runs are not joined: when GNSS returns after dead reckoning the position jumps, and a
            # joining segment would draw a path the vehicle never took. The gap is one epoch.
            ax.plot(e[a:b], n[a:b], color=STATE_COLOURS[state], lw=1.2, label=lab)
        for k, (_, x, y) in enumerate(g["collisions"]):
            ax.plot(x, y, "o", ms=14, mfc="none", mec="black", mew=1.5,
                    label="truth collision" if k == 0 else None)
        for k, (no, x, y) in enumerate(g["events"]):
            ax.plot(x, y, "*", ms=15, color="red", mec="darkred", label="detected event" if k == 0 else None)
            ax.annotate(str(no), (x, y), textcoords="offset points", xytext=(7, 7), color="darkred",
                        fontweight="bold")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(loc="best", fontsize=8)
        ax.set_title("Track around %.6f, %.6f" % g["origin"])
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_errors(path, track, events, truth, truth_events):
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.5))
    t = track["t_s"]
    if truth is not None:
        errs = ev_mod.nav_errors(track, truth)
        ax.plot(t, errs["horizontal_m"], color="#1f77b4", lw=1.0, label="horizontal error")
    ax.plot(t, 2.0 * track["sigma_h_m"], color="#d62728", lw=1.0, ls="--", label="2 sigma_h")
    t_end = float(t[-1]) if len(t) else 0.0
    outages = [iv for kind in ev_mod.OUTAGE_KINDS
               for iv in ev_mod.intervals(truth_events or [], kind + "_start", kind + "_end", t_end)]
    for k, (a, b, _) in enumerate(sorted(outages)):
        ax.axvspan(a, b, color="grey", alpha=0.25, label="GNSS outage" if k == 0 else None)
    for kind, colour, label in (("canyon", "#f0c040", "urban canyon"), ("viaduct", "#80c0f0", "viaduct")):
        ivs = ev_mod.intervals(truth_events or [], kind + "_start", kind + "_end", t_end)
        for k, (a, b, _) in enumerate(ivs):
            ax.axvspan(a, b, color=colour, alpha=0.18, label=label if k == 0 else None)
    for k, ev in enumerate(events):
        ax.axvline(float(ev["t_s"]), color="red", lw=0.8, ls=":",
                   label="detected event" if k == 0 else None)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[m]")
    ax.set_title("Horizontal error and 2-sigma bound" if truth is not None else
                 "2-sigma bound (no truth given)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _svg_points(xs, ys, tx):
    return " ".join("%.1f,%.1f" % tx(x, y) for x, y in zip(xs, ys))


def map_html(track, events, truth, truth_events, title="ibb replay"):
    """The self-contained HTML page as a string."""
    g = _geometry(track, events, truth, truth_events)
    w, h, pad = 800.0, 600.0, 30.0
    svg = ['<svg width="%d" height="%d" viewBox="0 0 %d %d" role="img">' % (w, h, w, h),
           '<rect width="100%" height="100%" fill="#fafafa" stroke="#ccc"/>']
    if g["origin"] is not None:
        xs, ys = [], []
        e, n = g["track"]
        has = np.array([s != "NONE" for s in track["state"]], dtype=bool)
        xs += list(e[has]); ys += list(n[has])
        if g["truth"] is not None:
            xs += list(g["truth"][0]); ys += list(g["truth"][1])
        for _, x, y in g["events"] + g["collisions"]:
            xs.append(x); ys.append(y)
        xmin, xmax, ymin, ymax = min(xs), max(xs), min(ys), max(ys)
        span = max(xmax - xmin, ymax - ymin, 1.0)
        scale = min((w - 2 * pad) / max(xmax - xmin, span * 1e-3, 1e-9),
                    (h - 2 * pad) / max(ymax - ymin, span * 1e-3, 1e-9))
        cx, cy = (xmin + xmax) / 2.0, (ymin + ymax) / 2.0

        def tx(x, y):
            return w / 2.0 + (x - cx) * scale, h / 2.0 - (y - cy) * scale

        if g["truth"] is not None:
            svg.append('<polyline fill="none" stroke="%s" stroke-width="4" stroke-opacity="0.5" '
                       'points="%s"><title>truth</title></polyline>'
                       % (TRUTH_COLOUR, _svg_points(g["truth"][0], g["truth"][1], tx)))
        for state, a, b in _state_runs(track["state"]):
            svg.append('<polyline fill="none" stroke="%s" stroke-width="2" points="%s">'
                       '<title>%s</title></polyline>'
                       % (STATE_COLOURS[state], _svg_points(e[a:b], n[a:b], tx), state))
        for t_s, x, y in g["collisions"]:
            px, py = tx(x, y)
            svg.append('<circle cx="%.1f" cy="%.1f" r="10" fill="none" stroke="black" stroke-width="2">'
                       '<title>truth collision t=%.3f s</title></circle>' % (px, py, t_s))
        for no, x, y in g["events"]:
            px, py = tx(x, y)
            pts = []
            for k in range(10):
                r = 9.0 if k % 2 == 0 else 4.0
                a = math.pi / 2 + k * math.pi / 5
                pts.append("%.1f,%.1f" % (px + r * math.cos(a), py - r * math.sin(a)))
            svg.append('<polygon fill="red" stroke="darkred" points="%s"><title>event %s</title></polygon>'
                       % (" ".join(pts), html.escape(str(no))))
            svg.append('<text x="%.1f" y="%.1f" fill="darkred" font-weight="bold" font-size="14">%s</text>'
                       % (px + 9, py - 9, html.escape(str(no))))
        # Scale bar: a round length near a fifth of the width.
        bar_m = 10.0 ** math.floor(math.log10(max((w / 5.0) / scale, 1e-3)))
        for mult in (5.0, 2.0, 1.0):
            if mult * bar_m * scale <= w / 4.0:
                bar_m *= mult
                break
        svg.append('<line x1="%.1f" y1="%.1f" x2="%.1f" y2="%.1f" stroke="black" stroke-width="3"/>'
                   % (pad, h - pad / 2, pad + bar_m * scale, h - pad / 2))
        svg.append('<text x="%.1f" y="%.1f" font-size="12">%g m</text>' % (pad, h - pad / 2 - 5, bar_m))
        svg.append('<text x="%.1f" y="20" font-size="12">N &#8593;  origin %.6f, %.6f</text>'
                   % (pad, g["origin"][0], g["origin"][1]))
    else:
        svg.append('<text x="20" y="40">no position in the track</text>')
    svg.append("</svg>")

    rows = []
    for i, ev in enumerate(events):
        def c(k, spec):
            v = ev.get(k)
            return "" if v is None else spec % v
        rows.append("<tr><td>%s</td><td>%s</td><td>%s</td><td>%s</td><td>%s</td><td>%s</td>"
                    "<td>%s</td><td>%s</td><td>%s</td></tr>"
                    % (html.escape(str(ev.get("event_no", i + 1))), c("crash_no", "%d"),
                       c("t_s", "%.3f"), html.escape(ev.get("utc") or ""), c("lat_deg", "%.9f"),
                       c("lon_deg", "%.9f"), c("sigma_h_m", "%.1f"),
                       html.escape(ev.get("nav_state") or ""), c("delta_v_kmh", "%.1f")))
    legend = " ".join('<span style="color:%s">&#9632; %s</span>' % (col, s)
                      for s, col in STATE_COLOURS.items())
    legend += ' <span style="color:%s">&#9632; truth</span> <span style="color:red">&#9733; detected ' \
              'event</span> &#9711; truth collision' % TRUTH_COLOUR
    table = ("<table><tr><th>event</th><th>crash</th><th>t_s</th><th>UTC</th><th>lat_deg</th>"
             "<th>lon_deg</th><th>sigma_h_m</th><th>state</th><th>delta-V km/h</th></tr>%s</table>"
             % "".join(rows)) if rows else "<p>No collision detected.</p>"
    return ("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>%s</title>\n"
            "<style>body{font-family:sans-serif;margin:1em}table{border-collapse:collapse}"
            "td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}</style></head>\n"
            "<body><h1>%s</h1>\n<p>%s</p>\n%s\n<h2>Events</h2>\n%s\n</body></html>\n"
            % (html.escape(title), html.escape(title), legend, "\n".join(svg), table))


EVENT_TRACE_MAX = 6


def _event_log(run_dir):
    """The replayed log named by summary.json, or None when there is none to read."""
    import json
    try:
        with open(os.path.join(run_dir, "summary.json"), encoding="utf-8") as f:
            path = json.load(f).get("log")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(path, str) or not os.path.isfile(path):
        return None
    from ibb import log as ibb_log
    try:
        return ibb_log.read_log(path)
    except (ibb_log.LogError, OSError):
        return None


def plot_event_traces(path, data, track, events):
    """events.png: acceleration, curvature and delta-V around each event (see the module doc)."""
    from ibb import sensors
    plt = _pyplot()
    evs = events[:EVENT_TRACE_MAX]
    fig, axes = plt.subplots(3, len(evs), figsize=(4.2 * len(evs), 8.0), squeeze=False)
    t = data.imu["t_us"].astype(float) * 1e-6
    acc = data.imu["accel"].astype(float) * sensors.accel_mps2_per_count(data.header.accel_fs_g)
    wz = np.degrees(data.imu["gyro"][:, 2].astype(float) * sensors.gyro_rads_per_count(data.header.gyro_fs_dps))
    tt = np.asarray(track["t_s"], dtype=float)
    sp = np.asarray(track["speed_mps"], dtype=float)
    for k, ev in enumerate(evs):
        t0 = float(ev["t_s"])
        pre = (t >= t0 - 2.0) & (t < t0 - 0.5)
        win = (t >= t0 - 1.0) & (t <= t0 + 3.0)
        a = acc[win] - (acc[pre].mean(axis=0) if pre.any() else 0.0)
        x = t[win] - t0
        ok = np.isfinite(sp)
        v = np.interp(t[win], tt[ok], sp[ok]) if ok.sum() >= 2 else np.full(win.sum(), np.nan)
        curv = np.abs(wz[win]) / np.maximum(np.nan_to_num(v, nan=0.0), 0.5)
        ax = axes[0][k]
        ax.plot(x, np.linalg.norm(a, axis=1), lw=0.8)
        ax.axhline(3.7, color="r", ls="--", lw=0.8)
        ax.set_title("event %s: %s, %.1f km/h" % (ev.get("event_no"), ev.get("trigger"), ev.get("delta_v_kmh") or 0.0))
        ax.set_ylabel("|a| - pre-event mean, m/s^2")
        ax = axes[1][k]
        ax.plot(x, curv, lw=0.8, color="#2ca02c")
        ax.axhline(15.0, color="r", ls="--", lw=0.8)
        ax.set_ylabel("|z rate| / speed, deg/m")
        ax.set_xlabel("s after time zero")
        ax = axes[2][k]
        ms = np.arange(26) * 10.0
        for key, lab in (("pulse_lon_kmh", "longitudinal"), ("pulse_lat_kmh", "lateral")):
            vals = ev.get(key)
            if isinstance(vals, list) and len(vals) == 26:
                ax.plot(ms, [np.nan if q is None else q for q in vals], marker=".", lw=0.8, label=lab)
        if ev.get("trigger_kmh") is not None:
            for sgn in (1, -1):
                ax.axhline(sgn * float(ev["trigger_kmh"]), color="r", ls="--", lw=0.8)
        ax.set_xlabel("ms after time zero")
        ax.set_ylabel("cumulative delta-V, km/h")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def make_plots(run_dir, out_dir, truth_path=None, events_truth_path=None):
    track_path, events_path = ev_mod.run_paths(run_dir)
    track = ev_mod.load_track(track_path)
    events = ev_mod.load_events(events_path)
    truth = ev_mod.load_truth(truth_path) if truth_path else None
    truth_events = ev_mod.load_truth_events(events_truth_path) if events_truth_path else None
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as e:
        raise InputError(out_dir, "cannot create output directory: %s" % (e.strerror or e))
    if not os.path.isdir(out_dir):
        raise InputError(out_dir, "output path is not a directory")
    paths = [os.path.join(out_dir, n) for n in ("track.png", "errors.png", "map.html")]
    try:
        plot_track(paths[0], track, events, truth, truth_events)
        plot_errors(paths[1], track, events, truth, truth_events)
        with open(paths[2], "w", encoding="utf-8") as f:
            f.write(map_html(track, events, truth, truth_events, title="ibb replay: %s" % run_dir))
        data = _event_log(run_dir) if events else None
        if data is not None and len(data.imu):
            paths.append(os.path.join(out_dir, "events.png"))
            plot_event_traces(paths[-1], data, track, events)
    except OSError as e:
        raise InputError(getattr(e, "filename", None) or out_dir, "cannot write: %s" % (e.strerror or e))
    return paths


def main(argv=None):
    ap = argparse.ArgumentParser(prog=PROG, description="Plot an ibb-sim replay.")
    ap.add_argument("run", metavar="DIR", help="ibb-sim output directory")
    ap.add_argument("--truth", metavar="LOG.truth.csv")
    ap.add_argument("--events-truth", metavar="LOG.events.csv")
    ap.add_argument("--out-dir", required=True, metavar="DIR2")
    args = ap.parse_args(argv)
    try:
        paths = make_plots(args.run, args.out_dir, args.truth, args.events_truth)
    except InputError as e:
        print("%s: %s" % (PROG, e), file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    return 0
