"""ibb-report wording from the events' own numbers, and ibb-plot output files."""

import json
import math
import os
import subprocess
import sys

import pytest

TOOLS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, TOOLS)

from ibb import report  # noqa: E402

REPORT = os.path.join(TOOLS, "ibb-report")
PLOT = os.path.join(TOOLS, "ibb-plot")


def ev(**kw):
    e = {"event_no": 1, "crash_no": 1, "t_s": 123.456, "trigger_t_s": 123.478, "end_t_s": 123.701,
         "trigger": "delta_v", "lat_deg": 48.137154321, "lon_deg": 11.575493218, "h_m": 519.4,
         "sigma_h_m": 2.4, "nav_state": "GNSS", "speed_kmh": 52.3, "heading_deg": 87.6,
         "delta_v_kmh": 23.7, "delta_v_lon_kmh": -22.1, "delta_v_lat_kmh": 4.3, "max_delta_v_ms": 85.0,
         "pulse_lon_kmh": [0.0] * 26, "pulse_lat_kmh": [0.0] * 26, "clipped_samples": 0,
         "utc": "2026-03-01T10:11:12.345Z"}
    e.update(kw)
    if "t_s" in kw:
        e.setdefault("trigger_t_s", None)
        if "trigger_t_s" not in kw:
            e["trigger_t_s"], e["end_t_s"] = kw["t_s"] + 0.022, kw["t_s"] + 0.245
    return e


@pytest.mark.parametrize("lon,lat,words", [
    (-22.1, 4.3, "frontal"),
    (15.0, 0.0, "rear"),
    (1.0, 12.0, "left side"),        # pushed to +y (right): struck on the left
    (0.0, -12.0, "right side"),
    (-10.0, 8.0, "frontal and left side (oblique)"),
    (6.0, -12.0, "right side and rear (oblique)"),
    (-10.0, 4.9, "frontal"),         # 4.9 < half of 10: not oblique
    (0.3, -0.2, "undetermined"),
    (None, None, "unknown"),
])
def test_impact_direction(lon, lat, words):
    assert report.impact_direction(lon, lat) == words


def test_position_trust_threshold():
    # sigma_h_m is the DRMS; trusted when 2 DRMS <= 150 m -> 75 m
    assert report.R95_PER_SIGMA == 2.0
    assert report.position_trusted(74.9) is True
    assert report.position_trusted(75.1) is False
    assert report.position_trusted(None) is None


def test_compass():
    assert report.compass(0.0) == "N" and report.compass(359.0) == "N"
    assert report.compass(87.6) == "E" and report.compass(225.0) == "SW"


def write_run(tmp_path, events):
    d = tmp_path / "run"
    d.mkdir(exist_ok=True)
    (d / "events.json").write_text(json.dumps(events))
    return d


def run_tool(tool, *args):
    p = subprocess.run([tool] + [str(a) for a in args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def test_text_report_numbers_come_from_events(tmp_path):
    d = write_run(tmp_path, [ev(), ev(event_no=2, crash_no=1, t_s=125.0, trigger_t_s=125.02, end_t_s=125.2,
                                    nav_state="DR", sigma_h_m=12.6, delta_v_lon_kmh=3.0,
                                    delta_v_lat_kmh=14.0, delta_v_kmh=14.6, clipped_samples=12,
                                    utc=None, speed_kmh=17.9, heading_deg=181.0)])
    rc, out, err = run_tool(REPORT, d)
    assert rc == 0, err
    first, second = out.split("Accident report: event 2")
    assert "Accident report: event 1 (crash 1)" in first
    assert "2026-03-01T10:11:12.345Z" in first
    assert "device t = 123.456 s" in first and "trigger +0.022 s" in first
    assert "48.137154 N, 11.575493 E" in first and "48.137154321" in first
    assert "horizontal uncertainty 2.4 m DRMS" in first and "GNSS" in first
    assert "87.6 deg (E)" in first and "52.3 km/h" in first
    assert "max 23.7 km/h at 85 ms" in first and "longitudinal -22.1 km/h" in first
    assert "lateral +4.3 km/h" in first
    assert "Impact:" in first and "frontal" in first
    assert "Verdict:" in first and "Frontal collision, delta-V 24 km/h, at 52 km/h" in first
    assert "located by GNSS to 2.4 m (DRMS)" in first
    assert "Previous event:       1.54 s before this one" in second
    assert "Previous event" not in first
    assert "dead reckoning (GNSS outage)" in second
    assert "unknown (no receiver time)" in second
    assert "left side" in second and "181.0 deg (S)" in second
    assert "12 (accelerometer at full scale" in second and "lower bound" in second
    assert "Left side collision, delta-V 15 km/h, at 18 km/h; located by dead reckoning to 13 m" in second


def test_since_prev_taken_from_events_json():
    reps, _ = report.build_reports([ev(), ev(event_no=2, t_s=130.0, since_prev_s=6.5)])
    assert reps[0]["since_previous_s"] is None
    assert reps[1]["since_previous_s"] == 6.5   # the replay's own figure, not 130 - 123.456


def test_no_position_and_not_trusted(tmp_path):
    reps, _ = report.build_reports([ev(lat_deg=None, lon_deg=None, nav_state="NONE"),
                                    ev(nav_state="DEGRADED", sigma_h_m=80.0)])
    assert reps[0]["nav_words"] == "no position" and "no position available" in reps[0]["verdict"]
    assert reps[1]["position_trusted"] is False
    assert "NOT trusted" in reps[1]["verdict"] and "degraded" in reps[1]["nav_words"]
    txt = report.format_text(reps, None)
    assert "none (the navigator had no position)" in txt
    assert "NOT trusted: 95 % radius over 150 m" in txt


def test_empty_events(tmp_path):
    d = write_run(tmp_path, [])
    for fmt in ("text", "md"):
        rc, out, err = run_tool(REPORT, d, "--format", fmt)
        assert rc == 0 and out.strip() == "No collision detected.", (out, err)
    rc, out, _ = run_tool(REPORT, d, "--format", "json")
    assert rc == 0 and json.loads(out) == {"run": str(d), "events": [], "verdict": "No collision detected."}


def test_json_and_md_formats(tmp_path):
    d = write_run(tmp_path, [ev()])
    rc, out, err = run_tool(REPORT, d, "--format", "json")
    assert rc == 0, err
    obj = json.loads(out)
    r = obj["events"][0]
    assert r["impact"] == "frontal" and r["delta_v_kmh"] == 23.7 and r["speed_kmh"] == 52.3
    assert r["position_trusted"] is True and r["heading_compass"] == "E"
    assert "missed_truth_collisions" not in obj
    rc, out, err = run_tool(REPORT, d, "--format", "md")
    assert rc == 0, err
    assert "## Event 1 (crash 1)" in out and "| Field | Value |" in out
    assert "| Impact | frontal |" in out


def test_truth_events_comparison(tmp_path):
    d = write_run(tmp_path, [ev(t_s=10.2), ev(event_no=2, crash_no=2, t_s=25.0)])
    te = tmp_path / "LOG.events.csv"
    te.write_text("t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note\n"
                  "10.0,collision,25.0,frontal,100,,,\n"
                  "24.4,harsh_braking,,,800,,,\n"
                  "40.0,collision,12.0,rear,100,,,\n")
    rc, out, err = run_tool(REPORT, d, "--truth-events", te)
    assert rc == 0, err
    assert "collision at 10.000 s (detected +0.200 s), delta-V 25.0 km/h, frontal" in out
    assert "false alarm; nearest truth event harsh_braking at 24.400 s (+0.600 s)" in out
    assert "Missed truth collision at 40.000 s (delta-V 12.0 km/h, rear)" in out
    rc, out, _ = run_tool(REPORT, d, "--truth-events", te, "--format", "json")
    obj = json.loads(out)
    assert obj["events"][0]["truth"]["matched"] is True
    assert obj["missed_truth_collisions"] == [{"t_s": 40.0, "delta_v_kmh": 12.0, "direction": "rear"}]


def _one_error(rc, err, prog, *needles):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(prog + ": "), err
    for n in needles:
        assert n in lines[0], lines[0]


def test_report_errors(tmp_path):
    rc, _, err = run_tool(REPORT, tmp_path / "nope")
    _one_error(rc, err, "ibb-report", "no such run directory")
    d = tmp_path / "run"
    d.mkdir()
    rc, _, err = run_tool(REPORT, d)
    _one_error(rc, err, "ibb-report", "events.json", "no such file")
    (d / "events.json").write_text("[\n  {\"t_s\": 1.0,,}\n]")
    rc, _, err = run_tool(REPORT, d)
    _one_error(rc, err, "ibb-report", "events.json: line 2:", "invalid JSON")
    (d / "events.json").write_text('[{"t_s": 1.0, "nav_state": 3}]')
    rc, _, err = run_tool(REPORT, d)
    _one_error(rc, err, "ibb-report", "nav_state is not a string")
    (d / "events.json").write_text('[{"t_s": 1.0, "pulse_lon_kmh": ["a"]}]')
    rc, _, err = run_tool(REPORT, d)
    _one_error(rc, err, "ibb-report", "pulse_lon_kmh")
    (d / "events.json").write_text('[{"t_s": 1.0, "pulse_lon_kmh": [0.0, null]}]')  # NaN slots: allowed
    rc, out, err = run_tool(REPORT, d)
    assert rc == 0, err
    rc, _, err = run_tool(REPORT, d, "--truth-events", tmp_path / "none.csv")
    _one_error(rc, err, "ibb-report", "none.csv", "no such file")
    (tmp_path / "bad.csv").write_text("t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note\n"
                                      "x,collision,,,,,,\n")
    rc, _, err = run_tool(REPORT, d, "--truth-events", tmp_path / "bad.csv")
    _one_error(rc, err, "ibb-report", "bad.csv: line 2:", "t_s is not a number")
    rc, _, err = run_tool(REPORT, d, "--format", "pdf")
    assert rc == 2 and "invalid choice" in err


# ---------------------------------------------------------------------------------------------
# ibb-plot

A, F = 6378137.0, 1.0 / 298.257223563
E2 = F * (2.0 - F)
LAT0, LON0 = 48.137, 11.575


def _deg(north_m, east_m):
    s = math.sin(math.radians(LAT0))
    m = A * (1.0 - E2) / (1.0 - E2 * s * s) ** 1.5
    n = A / math.sqrt(1.0 - E2 * s * s)
    return LAT0 + math.degrees(north_m / m), LON0 + math.degrees(east_m / (n * math.cos(math.radians(LAT0))))


def plot_fixture(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    rows = ["t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,speed_mps,"
            "sigma_h_m,sigma_v_m,state"]
    truth = ["t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg"]
    for k in range(0, 3001):
        t = k / 100.0
        lat, lon = _deg(50.0 * math.sin(t / 5.0), 10.0 * t)
        truth.append("%.3f,%.10f,%.10f,500,0,10,0,0,0,90" % (t, lat, lon))
    for k in range(300):
        t = k / 10.0
        state = "NONE" if k < 3 else ("DR" if 10.0 <= t < 15.0 else ("DEGRADED" if 15.0 <= t < 17.0 else "GNSS"))
        if state == "NONE":
            rows.append("%.1f,,,,,,,,,,,,,NONE" % t)
            continue
        lat, lon = _deg(50.0 * math.sin(t / 5.0) + 1.5, 10.0 * t)
        rows.append("%.1f,%.10f,%.10f,500,0,10,0,0,0,90,10,%.2f,2,%s" % (t, lat, lon, 1.0 + 0.2 * (t % 5), state))
    (d / "track.csv").write_text("\n".join(rows) + "\n")
    lat, lon = _deg(50.0 * math.sin(20.0 / 5.0), 200.0)
    (d / "events.json").write_text(json.dumps([ev(t_s=20.1, lat_deg=lat, lon_deg=lon),
                                               ev(event_no=2, crash_no=2, t_s=26.0, lat_deg=None,
                                                  lon_deg=None, nav_state="NONE")]))
    (tmp_path / "LOG.truth.csv").write_text("\n".join(truth) + "\n")
    (tmp_path / "LOG.events.csv").write_text(
        "t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note\n"
        "10.0,tunnel_start,,,,,,\n15.0,tunnel_end,,,,,,\n20.0,collision,25,frontal,100,,,\n")
    return d, lat, lon


def test_plot_writes_files(tmp_path):
    d, lat, lon = plot_fixture(tmp_path)
    out = tmp_path / "plots"
    rc, stdout, err = run_tool(PLOT, d, "--truth", tmp_path / "LOG.truth.csv",
                               "--events-truth", tmp_path / "LOG.events.csv", "--out-dir", out)
    assert rc == 0, err
    paths = stdout.split()
    assert [os.path.basename(p) for p in paths] == ["track.png", "errors.png", "map.html"]
    for p in paths[:2]:
        with open(p, "rb") as f:
            head = f.read(8)
        assert head == b"\x89PNG\r\n\x1a\n" and os.path.getsize(p) > 10000
    html = open(paths[2], encoding="utf-8").read()
    assert html.startswith("<!DOCTYPE html>") and "<svg" in html and "<polyline" in html
    # self-contained: nothing fetched from anywhere
    for bad in ("http:", "https:", "//", "<script", "src=", "href=", "url("):
        assert bad not in html.replace("<!DOCTYPE html>", ""), bad
    assert ("%.9f" % lat) in html and ("%.9f" % lon) in html
    assert html.count("<polygon") == 1          # event 2 has no position: in the table, not drawn
    assert html.count("<circle") == 1           # one truth collision
    assert html.count("<tr>") == 3              # header + 2 events
    # the SVG is well-formed XML and every drawn point lies inside its 800 x 600 view box
    import xml.etree.ElementTree as ET
    svg = ET.fromstring(html[html.index("<svg"):html.index("</svg>") + 6])
    pts = [tuple(map(float, p.split(","))) for el in svg.iter() if el.get("points")
           for p in el.get("points").split()]
    assert len(pts) > 300
    assert all(0.0 <= x <= 800.0 and 0.0 <= y <= 600.0 for x, y in pts)
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    assert max(xs) - min(xs) > 700              # the 300 m wide drive fills the width


def test_plot_without_truth_and_empty_events(tmp_path):
    d, _, _ = plot_fixture(tmp_path)
    (d / "events.json").write_text("[]")
    out = tmp_path / "p2"
    rc, stdout, err = run_tool(PLOT, d, "--out-dir", out)
    assert rc == 0, err
    for p in stdout.split():
        assert os.path.getsize(p) > 0
    assert "No collision detected." in open(out / "map.html").read()


def test_plot_errors(tmp_path):
    rc, _, err = run_tool(PLOT, tmp_path / "nope", "--out-dir", tmp_path / "o")
    _one_error(rc, err, "ibb-plot", "no such run directory")
    d, _, _ = plot_fixture(tmp_path)
    (tmp_path / "bad.truth.csv").write_text("t_s,lat_deg\n")
    rc, _, err = run_tool(PLOT, d, "--truth", tmp_path / "bad.truth.csv", "--out-dir", tmp_path / "o")
    _one_error(rc, err, "ibb-plot", "bad.truth.csv: line 1:")
    (tmp_path / "afile").write_text("x")
    rc, _, err = run_tool(PLOT, d, "--out-dir", tmp_path / "afile")
    _one_error(rc, err, "ibb-plot", "afile")
    rc, _, err = run_tool(PLOT, d)
    assert rc == 2 and "--out-dir" in err


def test_map_thins_200hz_truth():
    from ibb import plot
    import numpy as np
    n = 20001
    t = np.arange(n) / 200.0
    truth = {"t_s": t, "lat_deg": LAT0 + 1e-6 * t, "lon_deg": LON0 + 1e-5 * t,
             "h_m": np.full(n, 500.0), "vn_mps": np.zeros(n), "ve_mps": np.zeros(n), "vd_mps": np.zeros(n)}
    track = {"t_s": np.array([1.0, 2.0]), "lat_deg": np.array([LAT0, LAT0]),
             "lon_deg": np.array([LON0, LON0 + 1e-5]), "state": ["GNSS", "GNSS"],
             "sigma_h_m": np.array([1.0, 1.0]), "h_m": np.array([500.0, 500.0]),
             "speed_mps": np.array([1.0, 1.0])}
    page = plot.map_html(track, [], truth, [])
    truth_line = [ln for ln in page.splitlines() if "<title>truth</title>" in ln][0]
    pts = truth_line.split('points="')[1].split('"')[0].split()
    assert 4000 <= len(pts) <= plot.MAX_TRUTH_POINTS + 1
    # north up, east right: truth runs north-east, so x grows and y (SVG down) shrinks
    (x0, y0), (x1, y1) = [tuple(map(float, p.split(","))) for p in (pts[0], pts[-1])]
    assert x1 > x0 and y1 < y0


def test_plot_track_without_positions(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "track.csv").write_text("t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,"
                                 "speed_mps,sigma_h_m,sigma_v_m,state\n0.095000,,,,,,,-0.000,0.000,,,,,NONE\n")
    (d / "events.json").write_text(json.dumps([ev(lat_deg=None, lon_deg=None, nav_state="NONE")]))
    rc, stdout, err = run_tool(PLOT, d, "--out-dir", tmp_path / "o")
    assert rc == 0, err
    assert "no position in the track" in open(tmp_path / "o" / "map.html").read()
    assert all(os.path.getsize(p) > 0 for p in stdout.split())
