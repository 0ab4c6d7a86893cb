"""ibb-eval on synthetic fixtures with hand-computed expected values.

The fixtures move a truth vehicle east at constant speed (so linear interpolation of the 200 Hz truth is
exact) and build the estimated track by offsetting truth by known metres. The metre offsets are
converted to degrees here with the WGS-84 radii and checked against an independent ECEF chord
distance, so a wrong radius in tools/ibb/eval.py cannot hide behind the fixture.
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

TOOLS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, TOOLS)

from ibb import eval as ibb_eval  # noqa: E402

EVAL = os.path.join(TOOLS, "ibb-eval")

A = 6378137.0
F = 1.0 / 298.257223563
E2 = F * (2.0 - F)
LAT0, LON0, H0 = 48.137, 11.575, 520.0
SPEED = 10.0  # m/s east


def ecef(lat_deg, lon_deg, h):
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    n = A / math.sqrt(1.0 - E2 * math.sin(la) ** 2)
    return np.array([(n + h) * math.cos(la) * math.cos(lo), (n + h) * math.cos(la) * math.sin(lo),
                     (n * (1.0 - E2) + h) * math.sin(la)])


def offset_deg(lat_deg, h, north_m, east_m):
    s = math.sin(math.radians(lat_deg))
    m = A * (1.0 - E2) / (1.0 - E2 * s * s) ** 1.5
    n = A / math.sqrt(1.0 - E2 * s * s)
    return (math.degrees(north_m / (m + h)),
            math.degrees(east_m / ((n + h) * math.cos(math.radians(lat_deg)))))


def truth_at(t):
    """Truth position at time t: straight east at SPEED from (LAT0, LON0)."""
    dlat, dlon = offset_deg(LAT0, H0, 0.0, SPEED * t)
    return LAT0 + dlat, LON0 + dlon, H0


def write_truth(path, duration=60.0, hz=200):
    with open(path, "w") as f:
        f.write("t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg\n")
        for k in range(int(duration * hz) + 1):
            t = k / hz
            lat, lon, h = truth_at(t)
            f.write("%.4f,%.10f,%.10f,%.3f,0,%.3f,0,0,0,90\n" % (t, lat, lon, h, SPEED))


def write_track(path, times, north_m, states=None, sigma=None, dh=0.0, speed=SPEED, east_m=None):
    with open(path, "w") as f:
        f.write("t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,speed_mps,"
                "sigma_h_m,sigma_v_m,state\n")
        for i, t in enumerate(times):
            st = states[i] if states else "GNSS"
            if st == "NONE":
                f.write("%.4f,,,,,,,,,,,,,NONE\n" % t)
                continue
            lat, lon, h = truth_at(t)
            dlat, dlon = offset_deg(lat, h, north_m[i], east_m[i] if east_m else 0.0)
            sg = sigma[i] if sigma else 1.0
            f.write("%.4f,%.12f,%.12f,%.3f,0,%.3f,0,0,0,90,%.3f,%.3f,2.0,%s\n"
                    % (t, lat + dlat, lon + dlon, h + dh, SPEED, speed, sg, st))


def write_events(path, events):
    with open(path, "w") as f:
        json.dump(events, f)


def write_truth_events(path, rows):
    with open(path, "w") as f:
        f.write("t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note\n")
        for r in rows:
            f.write("%s\n" % ",".join(str(x) for x in r))


def event(no, t, lat=None, lon=None, dv=20.0, state="GNSS", sigma=1.5):
    return {"event_no": no, "crash_no": no, "t_s": t, "trigger_t_s": t + 0.03, "end_t_s": t + 0.2,
            "trigger": "delta_v", "lat_deg": lat, "lon_deg": lon, "h_m": H0, "sigma_h_m": sigma,
            "nav_state": state, "speed_kmh": 36.0, "heading_deg": 90.0, "delta_v_kmh": dv,
            "delta_v_lon_kmh": -dv, "delta_v_lat_kmh": 1.0, "max_delta_v_ms": 80.0,
            "pulse_lon_kmh": [0.0] * 26, "pulse_lat_kmh": [0.0] * 26, "clipped_samples": 0,
            "utc": None}


@pytest.fixture
def run(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    truth = tmp_path / "LOG.truth.csv"
    write_truth(truth)
    return d, truth, tmp_path


TIMES = [0.1 * k + 0.0025 for k in range(590)]  # off the 200 Hz grid: exercises interpolation


def test_fixture_offset_is_3m_by_ecef():
    lat, lon, h = truth_at(12.3)
    dlat, _ = offset_deg(lat, h, 3.0, 0.0)
    d = np.linalg.norm(ecef(lat + dlat, lon, h) - ecef(lat, lon, h))
    assert d == pytest.approx(3.0, abs=1e-6)
    dlat, dlon = offset_deg(lat, h, 0.0, 4.0)
    assert np.linalg.norm(ecef(lat, lon + dlon, h) - ecef(lat, lon, h)) == pytest.approx(4.0, abs=1e-6)


def test_constant_3m_north_offset(run):
    d, truth, _ = run
    write_track(d / "track.csv", TIMES, [3.0] * len(TIMES), dh=1.5, speed=10.2)
    write_events(d / "events.json", [])
    res = ibb_eval.evaluate(str(d), str(truth))
    nav = res["navigation"]
    assert nav["epochs_compared"] == len(TIMES)
    h = nav["horizontal_m"]
    assert h["rms"] == pytest.approx(3.0, abs=1e-3)
    assert h["p50"] == pytest.approx(3.0, abs=1e-3)
    assert h["p95"] == pytest.approx(3.0, abs=1e-3)
    assert h["max"] == pytest.approx(3.0, abs=1e-3)
    assert nav["vertical_m"]["rms"] == pytest.approx(1.5, abs=1e-3)
    assert nav["vertical_m"]["mean"] == pytest.approx(1.5, abs=1e-3)
    assert nav["speed_mps"]["mean"] == pytest.approx(0.2, abs=1e-3)
    assert nav["by_state"]["GNSS"]["horizontal_m"]["rms"] == pytest.approx(3.0, abs=1e-3)
    assert nav["by_state"]["DR"]["epochs"] == 0
    assert res["detection"] is None


def test_east_offset_uses_prime_vertical_radius(run):
    d, truth, _ = run
    write_track(d / "track.csv", TIMES, [0.0] * len(TIMES), east_m=[4.0] * len(TIMES))
    write_events(d / "events.json", [])
    nav = ibb_eval.evaluate(str(d), str(truth))["navigation"]
    assert nav["horizontal_m"]["rms"] == pytest.approx(4.0, abs=1e-3)


def test_percentiles_and_states(run):
    d, truth, _ = run
    times = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    north = [1.0, 2.0, 3.0, 4.0, 5.0, 4.0, 4.0, 0.0]
    states = ["GNSS"] * 5 + ["DR", "DEGRADED", "NONE"]
    write_track(d / "track.csv", times, north, states=states)
    write_events(d / "events.json", [])
    nav = ibb_eval.evaluate(str(d), str(truth))["navigation"]
    assert nav["epochs"] == 8 and nav["epochs_with_position"] == 7
    assert nav["state_epochs"] == {"NONE": 1, "GNSS": 5, "DR": 1, "DEGRADED": 1}
    g = nav["by_state"]["GNSS"]["horizontal_m"]
    # |e| = 1..5: rms sqrt(55/5), p50 3, p95 (numpy linear) 4 + 0.8 * 1 = 4.8, max 5
    assert g["rms"] == pytest.approx(math.sqrt(11.0), abs=1e-3)
    assert g["p50"] == pytest.approx(3.0, abs=1e-3)
    assert g["p95"] == pytest.approx(4.8, abs=1e-3)
    assert g["max"] == pytest.approx(5.0, abs=1e-3)
    assert nav["by_state"]["DR"]["horizontal_m"]["rms"] == pytest.approx(4.0, abs=1e-3)
    assert nav["by_state"]["DEGRADED"]["epochs"] == 1
    # overall over 7 epochs: 1,2,3,4,5,4,4 -> mean of squares (1+4+9+16+25+16+16)/7 = 87/7
    assert nav["horizontal_m"]["rms"] == pytest.approx(math.sqrt(87.0 / 7.0), abs=1e-3)


def test_track_outside_truth_is_not_compared(run):
    d, truth, _ = run
    write_track(d / "track.csv", [10.0, 20.0], [1.0, 1.0])
    # append a row after the truth ends (truth 0..60 s), positions copied from the last row
    lines = (d / "track.csv").read_text().splitlines()
    last = lines[-1].split(",")
    last[0] = "70.0"
    (d / "track.csv").write_text("\n".join(lines + [",".join(last)]) + "\n")
    write_events(d / "events.json", [])
    nav = ibb_eval.evaluate(str(d), str(truth))["navigation"]
    assert nav["epochs_compared"] == 2 and nav["epochs_outside_truth"] == 1


def test_outage_consistency_and_r144(run):
    d, truth, tmp = run
    times = [0.1 * k for k in range(1, 600)]
    north, sigma = [], []
    for t in times:
        if 20.0 <= t <= 30.0:
            north.append(t - 20.0)            # grows 0..10 m in the tunnel
        elif 40.0 <= t <= 50.0:
            north.append(30.0)                # urban canyon
        else:
            north.append(3.0)
        sigma.append(2.025)  # 2 sigma = 4.05 m: no epoch sits on the bound
    states = ["DR" if 20.0 < t < 30.0 else "GNSS" for t in times]
    write_track(d / "track.csv", times, north, states=states, sigma=sigma)
    write_events(d / "events.json", [])
    ev = tmp / "LOG.events.csv"
    write_truth_events(ev, [(20.0, "tunnel_start", "", "", "", "", "", ""),
                            (30.0, "tunnel_end", "", "", "", "", "", ""),
                            (40.0, "canyon_start", "", "", "", "", "", ""),
                            (50.0, "canyon_end", "", "", "", "", "", "")])
    nav = ibb_eval.evaluate(str(d), str(truth), str(ev))["navigation"]
    assert len(nav["outages"]) == 1
    o = nav["outages"][0]
    assert o["duration_s"] == pytest.approx(10.0)
    assert o["closed"] is True
    assert o["max_horizontal_m"] == pytest.approx(10.0, abs=0.11)  # last epoch at/under 30.0 s
    # within 2 sigma (4.05 m): the 3 m epochs and tunnel epochs with t - 20 <= 4.05
    err = np.array(north)
    want = np.mean(err <= 4.05)
    assert nav["consistency"]["within_2sigma_fraction"] == pytest.approx(want, abs=1e-3)
    # sigma_h_m is a DRMS: a circular 2-D Gaussian has 1 - exp(-k^2) within k DRMS
    assert nav["consistency"]["expected_2sigma_fraction"] == pytest.approx(0.9817, abs=1e-4)
    assert nav["consistency"]["expected_1sigma_fraction"] == pytest.approx(0.6321, abs=1e-4)
    r = nav["un_r144"]
    assert r["open_sky"]["p95_horizontal_m"] == pytest.approx(3.0, abs=1e-3)
    assert r["open_sky"]["pass"] is True
    assert r["urban_canyon"]["p95_horizontal_m"] == pytest.approx(30.0, abs=1e-3)
    assert r["urban_canyon"]["limit_m"] == 40.0 and r["urban_canyon"]["pass"] is True


def test_r144_fails_and_canyon_skipped_without_markers(run):
    d, truth, tmp = run
    write_track(d / "track.csv", TIMES, [16.0] * len(TIMES))
    write_events(d / "events.json", [])
    ev = tmp / "LOG.events.csv"
    write_truth_events(ev, [(5.0, "pothole", "", "", "", "", "", "")])
    r = ibb_eval.evaluate(str(d), str(truth), str(ev))["navigation"]["un_r144"]
    assert r["open_sky"]["pass"] is False
    assert r["urban_canyon"] is None and r["canyon_segments"] == 0


def test_unclosed_tunnel_runs_to_end(run):
    d, truth, tmp = run
    write_track(d / "track.csv", TIMES, [2.0] * len(TIMES))
    write_events(d / "events.json", [])
    ev = tmp / "LOG.events.csv"
    write_truth_events(ev, [(50.0, "tunnel_start", "", "", "", "", "", "")])
    o = ibb_eval.evaluate(str(d), str(truth), str(ev))["navigation"]["outages"]
    assert len(o) == 1 and o[0]["closed"] is False and o[0]["end_t_s"] == pytest.approx(60.0)


def _detection_fixture(run):
    d, truth, tmp = run
    write_track(d / "track.csv", TIMES, [0.0] * len(TIMES))
    lat, lon, h = truth_at(10.0)
    dlat, dlon = offset_deg(lat, h, 0.0, 5.0)     # detected 5 m east of the truth position
    write_events(d / "events.json", [event(1, 10.2, lat + dlat, lon + dlon, dv=18.0),
                                     event(2, 25.0, lat, lon, dv=9.0)])
    ev = tmp / "LOG.events.csv"
    write_truth_events(ev, [(10.0, "collision", 20.0, "frontal", 100, "", "", "car"),
                            (24.5, "pothole", "", "", 50, "", "", ""),
                            (25.2, "tunnel_start", "", "", "", "", "", ""),
                            (40.0, "collision", 15.0, "rear", 100, "", "", ""),
                            (50.0, "door_slam", "", "", "", "", "", "")])
    return d, truth, ev


def test_detection_tp_fa_missed(run):
    d, truth, ev = _detection_fixture(run)
    det = ibb_eval.evaluate(str(d), str(truth), str(ev), 1.0)["detection"]
    assert det["truth_collisions"] == 2 and det["detected_events"] == 2
    assert det["true_positives"] == 1 and det["missed"] == 1 and det["false_alarms"] == 1
    assert det["detection_rate"] == pytest.approx(0.5)
    assert det["drive_hours"] == pytest.approx(60.0 / 3600.0)
    assert det["false_alarms_per_hour"] == pytest.approx(60.0)
    m = det["matches"][0]
    assert m["event_no"] == 1 and m["truth_t_s"] == 10.0
    assert m["latency_s"] == pytest.approx(0.2)
    assert m["trigger_latency_s"] == pytest.approx(0.23)
    assert m["position_error_m"] == pytest.approx(5.0, abs=1e-3)
    assert m["delta_v_error_kmh"] == pytest.approx(-2.0)
    assert det["delta_v_error_kmh"]["mean"] == pytest.approx(-2.0)
    assert det["latency_s"]["mean"] == pytest.approx(0.2)
    fa = det["false_alarm_events"][0]
    # the tunnel marker at 25.2 is nearer but is an environment interval, not a nuisance
    assert fa["event_no"] == 2 and fa["nearest_nuisance_kind"] == "pothole"
    assert fa["nearest_nuisance_dt_s"] == pytest.approx(0.5)
    assert det["missed_collisions"][0]["t_s"] == 40.0
    assert m["impact"] == "frontal" and m["impact_agrees"] is True   # dv_lon -18, dv_lat +1
    assert det["impact_agreement"] == {"n": 1, "agree": 1, "fraction": 1.0}
    assert det["missed_collisions"][0]["direction"] == "rear"


def test_match_window_and_one_to_one(run):
    d, truth, tmp = run
    write_track(d / "track.csv", TIMES, [0.0] * len(TIMES))
    write_events(d / "events.json", [event(1, 11.5), event(2, 30.3), event(3, 30.1)])
    ev = tmp / "LOG.events.csv"
    write_truth_events(ev, [(10.0, "collision", 20.0, "frontal", "", "", "", ""),
                            (30.0, "collision", "", "left", "", "", "", "")])
    det = ibb_eval.evaluate(str(d), str(truth), str(ev), 1.0)["detection"]
    # 11.5 is 1.5 s late: outside a 1 s window. 30.1 is closer than 30.3 so it takes the collision.
    assert det["true_positives"] == 1 and det["false_alarms"] == 2
    assert det["matches"][0]["event_no"] == 3
    assert det["matches"][0]["delta_v_error_kmh"] is None  # truth delta-V empty
    assert det["matches"][0]["impact_agrees"] is False     # frontal detected, truth says left
    assert det["false_alarm_events"][0]["nearest_nuisance_kind"] is None
    det = ibb_eval.evaluate(str(d), str(truth), str(ev), 2.0)["detection"]
    assert det["true_positives"] == 2 and det["false_alarms"] == 1
    assert det["detection_rate"] == pytest.approx(1.0)


def test_match_events_unit():
    assert ibb_eval.match_events([1.0, 5.0], [1.2, 9.0], 0.5) == {0: 0}
    assert ibb_eval.match_events([1.0, 1.1], [1.05], 1.0) in ({0: 0}, {1: 0})
    assert ibb_eval.match_events([], [1.0], 1.0) == {}
    # exactly at the window edge counts
    assert ibb_eval.match_events([2.0], [1.0], 1.0) == {0: 0}


def test_event_without_position(run):
    d, truth, tmp = run
    write_track(d / "track.csv", TIMES, [0.0] * len(TIMES))
    write_events(d / "events.json", [event(1, 10.0, None, None, state="NONE")])
    ev = tmp / "LOG.events.csv"
    write_truth_events(ev, [(10.0, "collision", 20.0, "frontal", "", "", "", "")])
    det = ibb_eval.evaluate(str(d), str(truth), str(ev))["detection"]
    assert det["true_positives"] == 1 and det["matches"][0]["position_error_m"] is None
    assert det["position_error_m"]["n"] == 0


def cli(*args):
    p = subprocess.run([EVAL] + [str(a) for a in args], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


def test_cli_text_and_json(run):
    d, truth, ev = _detection_fixture(run)
    rc, out, err = cli("--run", d, "--truth", truth, "--events-truth", ev)
    assert rc == 0, err
    assert "horizontal" in out and "false alarm: event 2" in out and "pothole" in out
    rc, out, err = cli("--run", d, "--truth", truth, "--events-truth", ev, "--json")
    assert rc == 0, err
    obj = json.loads(out)
    assert set(obj) == {"run", "truth", "events_truth", "navigation", "detection"}
    assert obj["detection"]["true_positives"] == 1
    assert obj["navigation"]["horizontal_m"]["rms"] == pytest.approx(0.0, abs=1e-3)


def _err(rc, err, *needles):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ibb-eval: ")
    for n in needles:
        assert n in lines[0], lines[0]


def test_cli_errors(run):
    d, truth, tmp = run
    rc, _, err = cli("--run", tmp / "nope", "--truth", truth)
    _err(rc, err, "nope", "no such run directory")
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "track.csv", "no such file")
    write_track(d / "track.csv", TIMES[:5], [0.0] * 5)
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "events.json", "no such file")
    (d / "events.json").write_text('[\n{"t_s": 1.0},\n{"t_s": }\n]')
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "events.json: line 3:", "invalid JSON")
    (d / "events.json").write_text('{"t_s": 1.0}')
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "events.json", "JSON array")
    (d / "events.json").write_text('[{"event_no": 1}]')
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "event index 0", "missing t_s")
    (d / "events.json").write_text('[{"t_s": "soon"}]')
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "t_s is not a number")
    (d / "events.json").write_text('[{"t_s": 1.0, "delta_v_kmh": NaN}]')
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "delta_v_kmh is not a number")
    (d / "events.json").write_text('[{"t_s": 1.0, "lat_deg": -90.5, "lon_deg": 3}]')
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "event index 0", "lat_deg -90.5 out of range")
    (d / "events.json").write_text("[]")
    rc, _, err = cli("--run", d, "--truth", tmp / "missing.csv")
    _err(rc, err, "missing.csv", "no such file")
    rc, _, err = cli("--run", d, "--truth", truth, "--match-window-s", "-1")
    _err(rc, err, "--match-window-s")
    rc, _, err = cli("--run", d, "--truth", truth, "--events-truth", tmp / "ev_missing.csv")
    _err(rc, err, "ev_missing.csv", "no such file")


def _bad_track(d, text):
    (d / "track.csv").write_text(text)


HDR = ("t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg,speed_mps,"
       "sigma_h_m,sigma_v_m,state\n")
ROW = "1.0,48.1,11.5,500,0,10,0,0,0,90,10,1,2,GNSS\n"


@pytest.mark.parametrize("text,needles", [
    ("", ("track.csv", "empty file")),
    ("t_s,lat_deg\n1,2\n", ("track.csv: line 1:", "lon_deg")),
    (HDR + ROW + "2.0,48.1,x,500,0,10,0,0,0,90,10,1,2,GNSS\n", ("track.csv: line 3:", "lon_deg", "'x'")),
    (HDR + ROW + "2.0,48.1,11.5,500\n", ("track.csv: line 3:", "4 fields")),
    (HDR + ROW + "2.0,48.1,11.5,500,0,10,0,0,0,90,10,1,2,FLYING\n", ("line 3:", "unknown state")),
    (HDR + ROW + "2.0,,,,,,,,,,,,,GNSS\n", ("line 3:", "empty lat_deg")),
    (HDR + ROW + ROW, ("line 3:", "does not increase")),
    (HDR + "1.0,95,11.5,500,0,10,0,0,0,90,10,1,2,GNSS\n", ("line 2:", "out of range")),
    (HDR + "inf,48,11.5,500,0,10,0,0,0,90,10,1,2,GNSS\n", ("line 2:", "not finite")),
    (HDR + "1.0,48,181,500,0,10,0,0,0,90,10,1,2,GNSS\n", ("line 2:", "lon_deg 181.0 out of range")),
])
def test_track_errors(run, text, needles):
    d, truth, _ = run
    write_events(d / "events.json", [])
    _bad_track(d, text)
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, *needles)


def test_none_rows_accepted(run):
    d, truth, _ = run
    write_events(d / "events.json", [])
    # a NONE row exactly as ibb-sim writes it (attitude known, no position)
    _bad_track(d, HDR + "0.095000,,,,,,,-0.000,0.000,,,,,NONE\n" + ROW)
    rc, out, err = cli("--run", d, "--truth", truth, "--json")
    assert rc == 0, err
    assert json.loads(out)["navigation"]["state_epochs"]["NONE"] == 1


TRUTH_HDR = "t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg\n"


@pytest.mark.parametrize("text,needles", [
    (TRUTH_HDR + "0,48,11,500,0,10,0,0,0,90\n", ("needs at least 2 data rows",)),
    (TRUTH_HDR + "0,48,11,500,0,10,0,0,0,90\n0,48,11,500,0,10,0,0,0,90\n", ("line 3:", "does not increase")),
    (TRUTH_HDR + "0,48,11,500,0,10,0,0,0,90\n1,48,11,,0,10,0,0,0,90\n", ("line 3:", "empty h_m")),
    ("t_s,lat_deg,lon_deg\n", ("line 1:", "h_m")),
])
def test_truth_errors(run, text, needles):
    d, _, tmp = run
    write_track(d / "track.csv", TIMES[:5], [0.0] * 5)
    write_events(d / "events.json", [])
    bad = tmp / "bad.truth.csv"
    bad.write_text(text)
    rc, _, err = cli("--run", d, "--truth", bad)
    _err(rc, err, "bad.truth.csv", *needles)


@pytest.mark.parametrize("text,needles", [
    ("t_s,kind\n", ("line 1:", "delta_v_kmh")),
    ("t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note\n1.0,,,,,,,\n", ("line 2:", "empty kind")),
    ("t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note\n1.0,collision,big,,,,,\n",
     ("line 2:", "delta_v_kmh is not a number")),
    ("t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note\n,collision,1,,,,,\n",
     ("line 2:", "empty t_s")),
])
def test_truth_events_errors(run, text, needles):
    d, truth, tmp = run
    write_track(d / "track.csv", TIMES[:5], [0.0] * 5)
    write_events(d / "events.json", [])
    bad = tmp / "bad.events.csv"
    bad.write_text(text)
    rc, _, err = cli("--run", d, "--truth", truth, "--events-truth", bad)
    _err(rc, err, "bad.events.csv", *needles)


def test_not_utf8(run):
    d, truth, _ = run
    write_events(d / "events.json", [])
    (d / "track.csv").write_bytes(b"\xff\xfe\x00garbage")
    rc, _, err = cli("--run", d, "--truth", truth)
    _err(rc, err, "track.csv", "not UTF-8")


def test_truth_fast_and_careful_readers_agree(tmp_path, monkeypatch):
    p = tmp_path / "t.csv"
    write_truth(p, duration=10.0)
    fast = ibb_eval.load_truth(str(p))
    monkeypatch.setattr(ibb_eval, "_fast_numeric_csv", lambda path, req: None)
    slow = ibb_eval.load_truth(str(p))
    assert len(fast["t_s"]) == 2001
    for c in ibb_eval.TRUTH_COLUMNS:
        assert np.array_equal(fast[c], slow[c]), c


def test_radii_against_known_values():
    # WGS-84 at the equator: M = a (1 - e^2) = 6335439.327 m, N = a; at the pole both a^2 / b.
    m, n = ibb_eval.radii(0.0)
    assert m == pytest.approx(6335439.327, abs=1e-3) and n == pytest.approx(6378137.0, abs=1e-6)
    m, n = ibb_eval.radii(90.0)
    assert m == pytest.approx(6399593.626, abs=1e-3) and n == pytest.approx(6399593.626, abs=1e-3)


def test_indoor_is_an_outage_and_viaduct_is_not_open_sky(run):
    d, truth, tmp = run
    times = [0.1 * k for k in range(1, 600)]
    north = [20.0 if 10.0 <= t <= 20.0 else (8.0 if 30.0 <= t <= 40.0 else 1.0) for t in times]
    write_track(d / "track.csv", times, north)
    write_events(d / "events.json", [event(1, 35.0)])
    ev = tmp / "LOG.events.csv"
    write_truth_events(ev, [(10.0, "viaduct_start", "", "", "", "", "", ""),
                            (20.0, "viaduct_end", "", "", "", "", "", ""),
                            (30.0, "indoor_start", "", "", "", "", "", ""),
                            (34.9, "speed_bump", "", "", "", "", "", ""),
                            (35.05, "viaduct_start", "", "", "", "", "", ""),
                            (40.0, "indoor_end", "", "", "", "", "", "")])
    res = ibb_eval.evaluate(str(d), str(truth), str(ev))
    nav = res["navigation"]
    assert [o["kind"] for o in nav["outages"]] == ["indoor"]
    assert nav["outages"][0]["max_horizontal_m"] == pytest.approx(8.0, abs=1e-3)
    assert nav["un_r144"]["open_sky"]["p95_horizontal_m"] == pytest.approx(1.0, abs=1e-3)
    fa = res["detection"]["false_alarm_events"][0]
    assert fa["nearest_nuisance_kind"] == "speed_bump"   # viaduct_start at 35.05 is a marker


@pytest.mark.parametrize("body", ["", "0.095000,,,,,,,-0.000,0.000,,,,,NONE\n"])
def test_header_only_or_all_none_track(run, body):
    d, truth, _ = run
    write_events(d / "events.json", [])
    _bad_track(d, HDR + body)
    rc, out, err = cli("--run", d, "--truth", truth, "--json")
    assert rc == 0, err
    nav = json.loads(out)["navigation"]
    assert nav["epochs_compared"] == 0 and nav["horizontal_m"]["rms"] is None
    assert nav["consistency"]["within_2sigma_fraction"] is None
    assert nav["un_r144"]["open_sky"]["pass"] is None


@pytest.mark.parametrize("words,truth,want", [
    ("frontal", "front", True), ("rear", "rear", True), ("left side", "left", True),
    ("right side", "Right", True), ("frontal and left side (oblique)", "front", True),
    ("left side and frontal (oblique)", "front", False), ("rear", "front", False),
    ("undetermined", "front", None), ("frontal", "", None), ("frontal", "sideways", None),
])
def test_impact_agrees(words, truth, want):
    assert ibb_eval.impact_agrees(words, truth) is want
