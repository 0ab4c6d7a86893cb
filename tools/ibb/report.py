"""Accident report for each event an ibb-sim replay detected (RUN/events.json, docs/outputs.md).

Every number printed comes from events.json (or, with --truth-events, from the truth events CSV);
this module only derives words from them:
  - direction of impact from the signs of the cumulative delta-V in the vehicle frame (x forward,
    y right, docs/log-format.md): the delta-V points away from the impact, so negative longitudinal
    is a frontal impact, positive longitudinal a rear impact, positive lateral (pushed to the right)
    a left-side impact and negative lateral a right-side impact. The smaller component is named too
    (oblique) when it is at least half the larger one (more than 26.6 deg off the axis);
  - whether the position can be trusted in the eCall sense (EN 15722: 95 % confident the vehicle is
    within 150 m): sigma_h_m is the DRMS, and 2 DRMS <= 150 m is taken as trusted.
"""

import argparse
import json
import math
import sys

from ibb import eval as ev_mod
from ibb.eval import InputError

PROG = "ibb-report"

# The impact side is worked out in eval.py (ibb-eval scores it against the truth direction).
impact_direction = ev_mod.impact_direction
ECALL_TRUST_RADIUS_M = 150.0
# sigma_h_m is the horizontal DRMS (docs/outputs.md); 2 DRMS holds 95-98 % of a 2-D Gaussian error
# whatever its ellipticity, so "95 % within 150 m" is taken as 2 sigma_h_m <= 150 m (the same rule as
# the device's eCall MSD, firmware/record/msd.c).
R95_PER_SIGMA = 2.0

NAV_WORDS = {
    "GNSS": "GNSS",
    "DR": "dead reckoning (GNSS outage)",
    "DEGRADED": "dead reckoning, degraded (GNSS outage too long to be trusted)",
    "NONE": "no position",
}

COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


def compass(heading_deg):
    if heading_deg is None:
        return None
    return COMPASS[int(((heading_deg % 360.0) + 22.5) // 45.0) % 8]


def position_trusted(sigma_h_m):
    """eCall 'position can be trusted': 95 % radius within 150 m (None when sigma is unknown)."""
    if sigma_h_m is None:
        return None
    return bool(R95_PER_SIGMA * sigma_h_m <= ECALL_TRUST_RADIUS_M)


def _fmt(x, spec="%.1f", none="unknown"):
    return none if x is None else spec % x


def _latlon_text(lat, lon):
    if lat is None or lon is None:
        return None
    return "%.6f %s, %.6f %s" % (abs(lat), "N" if lat >= 0 else "S", abs(lon), "E" if lon >= 0 else "W")


def build_reports(events, truth_events=None, window_s=1.0):
    """One report dict per event, plus the truth collisions nobody detected (when truth given)."""
    match = {}
    collisions = []
    if truth_events is not None:
        collisions = [e for e in truth_events if e["kind"] == "collision"]
        match = ev_mod.match_events([float(e["t_s"]) for e in events], [c["t_s"] for c in collisions],
                                    window_s)
    reports = []
    prev_t = None
    for i, e in enumerate(events):
        g = e.get
        nav_state = g("nav_state") or "NONE"
        have_pos = g("lat_deg") is not None and g("lon_deg") is not None
        r = {
            "event_no": g("event_no", i + 1),
            "crash_no": g("crash_no"),
            "t_s": float(e["t_s"]),
            "trigger_t_s": g("trigger_t_s"),
            "end_t_s": g("end_t_s"),
            # ibb-sim's own since_prev_s when present, else the t_s difference to the previous event
            "since_previous_s": (g("since_prev_s") if g("since_prev_s") is not None
                                 else (None if prev_t is None else float(e["t_s"]) - prev_t)),
            "utc": g("utc"),
            "trigger": g("trigger"),
            "lat_deg": g("lat_deg"), "lon_deg": g("lon_deg"), "h_m": g("h_m"),
            "sigma_h_m": g("sigma_h_m"),
            "nav_state": nav_state,
            "nav_words": NAV_WORDS.get(nav_state, nav_state) if have_pos else "no position",
            "position_trusted": position_trusted(g("sigma_h_m")) if have_pos else False,
            "heading_deg": g("heading_deg"), "heading_compass": compass(g("heading_deg")),
            "speed_kmh": g("speed_kmh"),
            "delta_v_kmh": g("delta_v_kmh"),
            "delta_v_lon_kmh": g("delta_v_lon_kmh"), "delta_v_lat_kmh": g("delta_v_lat_kmh"),
            "max_delta_v_ms": g("max_delta_v_ms"),
            "impact": impact_direction(g("delta_v_lon_kmh"), g("delta_v_lat_kmh")),
            "clipped_samples": g("clipped_samples"),
        }
        prev_t = float(e["t_s"])
        if truth_events is not None:
            r["truth"] = _truth_for(e, i, match, collisions, truth_events)
        r["verdict"] = verdict(r)
        reports.append(r)
    missed = None
    if truth_events is not None:
        matched = set(match.values())
        missed = [{"t_s": c["t_s"], "delta_v_kmh": c["delta_v_kmh"], "direction": c["direction"]}
                  for j, c in enumerate(collisions) if j not in matched]
    return reports, missed


def _truth_for(e, i, match, collisions, truth_events):
    if i in match:
        c = collisions[match[i]]
        return {"matched": True, "kind": "collision", "t_s": c["t_s"], "dt_s": float(e["t_s"]) - c["t_s"],
                "delta_v_kmh": c["delta_v_kmh"], "direction": c["direction"]}
    others = [x for x in truth_events if x["kind"] not in ev_mod.INTERVAL_KINDS]
    if not others:
        return {"matched": False, "kind": None, "t_s": None, "dt_s": None, "delta_v_kmh": None,
                "direction": None}
    n = min(others, key=lambda x: abs(x["t_s"] - float(e["t_s"])))
    return {"matched": False, "kind": n["kind"], "t_s": n["t_s"], "dt_s": float(e["t_s"]) - n["t_s"],
            "delta_v_kmh": n["delta_v_kmh"], "direction": n["direction"]}


def verdict(r):
    """One plain-language sentence from the report's own fields."""
    impact = r["impact"]
    head = "Collision" if impact in ("unknown", "undetermined") else "%s collision" % impact.capitalize()
    parts = [head]
    if r["delta_v_kmh"] is not None:
        parts.append("delta-V %.0f km/h" % r["delta_v_kmh"])
    if r["speed_kmh"] is not None:
        parts.append("at %.0f km/h" % r["speed_kmh"])
    s = ", ".join(parts)
    if r["lat_deg"] is None or r["lon_deg"] is None:
        s += "; no position available"
    else:
        how = "by GNSS" if r["nav_state"] == "GNSS" else "by dead reckoning"
        if r["sigma_h_m"] is not None:
            sg = r["sigma_h_m"]
            s += "; located %s to %s m (DRMS)" % (how, ("%.1f" if sg < 10.0 else "%.0f") % sg)
        else:
            s += "; located %s, accuracy unknown" % how
        if r["position_trusted"] is False:
            s += ", position NOT trusted for an emergency call"
    if r["clipped_samples"]:
        s += "; accelerometer clipped, delta-V is a lower bound"
    return s + "."


# --------------------------------------------------------------------------------------------
# Output


def _rows(r):
    """(label, value) pairs shared by the text and Markdown formats."""
    crash = "event %s, crash %s" % (r["event_no"], _fmt(r["crash_no"], "%d"))
    times = "device t = %.3f s" % r["t_s"]
    if r["trigger_t_s"] is not None:
        times += ", trigger %+.3f s" % (r["trigger_t_s"] - r["t_s"])
    if r["end_t_s"] is not None:
        times += ", end %+.3f s" % (r["end_t_s"] - r["t_s"])
    ll = _latlon_text(r["lat_deg"], r["lon_deg"])
    if ll is None:
        pos = "none (the navigator had no position)"
    else:
        pos = "%s (%.9f, %.9f)" % (ll, r["lat_deg"], r["lon_deg"])
        if r["h_m"] is not None:
            pos += ", h %.1f m" % r["h_m"]
        pos += ", horizontal uncertainty %s m DRMS" % _fmt(r["sigma_h_m"])
        if r["position_trusted"] is not None:
            pos += " (%s)" % ("trusted: 95 %% within %.0f m" % ECALL_TRUST_RADIUS_M
                              if r["position_trusted"] else
                              "NOT trusted: 95 %% radius over %.0f m" % ECALL_TRUST_RADIUS_M)
    heading = "unknown" if r["heading_deg"] is None else "%.1f deg (%s)" % (r["heading_deg"],
                                                                        r["heading_compass"])
    dv = "max %s km/h" % _fmt(r["delta_v_kmh"])
    if r["max_delta_v_ms"] is not None:
        dv += " at %.0f ms" % r["max_delta_v_ms"]
    dv += ", longitudinal %s km/h, lateral %s km/h" % (_fmt(r["delta_v_lon_kmh"], "%+.1f"),
                                                     _fmt(r["delta_v_lat_kmh"], "%+.1f"))
    clipped = _fmt(r["clipped_samples"], "%d")
    if r["clipped_samples"]:
        clipped += " (accelerometer at full scale: delta-V is a lower bound)"
    rows = [
        ("Event", crash),
    ]
    if r["since_previous_s"] is not None:
        rows.append(("Previous event", "%.2f s before this one" % r["since_previous_s"]))
    rows += [
        ("UTC", r["utc"] or "unknown (no receiver time)"),
        ("Device time", times),
        ("Trigger rule", r["trigger"] or "unknown"),
        ("Position", pos),
        ("Navigation", r["nav_words"]),
        ("Heading before crash", heading),
        ("Speed before crash", _fmt(r["speed_kmh"], "%.1f km/h")),
        ("Delta-V", dv),
        ("Impact", r["impact"]),
        ("Clipped samples", clipped),
    ]
    t = r.get("truth")
    if t is not None:
        if t["matched"]:
            rows.append(("Truth", "collision at %.3f s (detected %+.3f s), delta-V %s km/h, %s"
                         % (t["t_s"], t["dt_s"], _fmt(t["delta_v_kmh"]), t["direction"] or "direction unknown")))
        elif t["kind"] is None:
            rows.append(("Truth", "no truth collision near this event: false alarm"))
        else:
            rows.append(("Truth", "no truth collision near this event: false alarm; nearest truth "
                         "event %s at %.3f s (%+.3f s)" % (t["kind"], t["t_s"], t["dt_s"])))
    rows.append(("Verdict", r["verdict"]))
    return rows


def format_text(reports, missed):
    if not reports:
        out = ["No collision detected."]
    else:
        out = []
        for r in reports:
            out.append("Accident report: event %s (crash %s)" % (r["event_no"], _fmt(r["crash_no"], "%d")))
            for k, v in _rows(r)[1:]:
                out.append("  %-21s %s" % (k + ":", v))
            out.append("")
    for m in missed or []:
        out.append("Missed truth collision at %.3f s (delta-V %s km/h, %s)"
                   % (m["t_s"], _fmt(m["delta_v_kmh"]), m["direction"] or "direction unknown"))
    return "\n".join(out).rstrip("\n") + "\n"


def _md_cell(s):
    return str(s).replace("|", "\\|").replace("\n", " ")


def format_md(reports, missed):
    if not reports:
        out = ["No collision detected.", ""]
    else:
        out = ["# Accident report", ""]
        for r in reports:
            out.append("## Event %s (crash %s)" % (r["event_no"], _fmt(r["crash_no"], "%d")))
            out.append("")
            out.append("| Field | Value |")
            out.append("|---|---|")
            for k, v in _rows(r)[1:]:
                out.append("| %s | %s |" % (_md_cell(k), _md_cell(v)))
            out.append("")
    if missed:
        out.append("## Missed truth collisions")
        out.append("")
        for m in missed:
            out.append("- %.3f s, delta-V %s km/h, %s" % (m["t_s"], _fmt(m["delta_v_kmh"]),
                                                        m["direction"] or "direction unknown"))
        out.append("")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(prog=PROG, description="Accident report from an ibb-sim replay.")
    ap.add_argument("run", metavar="DIR", help="ibb-sim output directory (reads DIR/events.json)")
    ap.add_argument("--truth-events", metavar="LOG.events.csv",
                    help="compare each event with the scenario's truth events")
    ap.add_argument("--match-window-s", type=float, default=1.0, metavar="S")
    ap.add_argument("--format", choices=("text", "json", "md"), default="text")
    args = ap.parse_args(argv)
    if not (args.match_window_s >= 0.0 and math.isfinite(args.match_window_s)):
        print("%s: --match-window-s must be a finite number >= 0" % PROG, file=sys.stderr)
        return 2
    try:
        _, events_path = ev_mod.run_paths(args.run)
        events = ev_mod.load_events(events_path)
        truth = ev_mod.load_truth_events(args.truth_events) if args.truth_events else None
    except InputError as e:
        print("%s: %s" % (PROG, e), file=sys.stderr)
        return 2
    reports, missed = build_reports(events, truth, args.match_window_s)
    if args.format == "json":
        obj = {"run": args.run, "events": reports,
               "verdict": None if reports else "No collision detected."}
        if truth is not None:
            obj["missed_truth_collisions"] = missed
        print(json.dumps(obj, indent=1, allow_nan=False))
    elif args.format == "md":
        sys.stdout.write(format_md(reports, missed))
    else:
        sys.stdout.write(format_text(reports, missed))
    return 0
