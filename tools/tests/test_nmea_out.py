"""ibb-sim replay --nmea: track.nmea against track.csv (docs/outputs.md, "track.nmea").

The sentences are read here by an independent parser written from the NMEA 0183 sentence definitions
(pynmea2 is not in tools/requirements.txt): checksum, length, field count, then every value against
the nav output it came from, to the sentence's resolution. Then the same file goes through the
project's own parser (`ibb-sim nmea`) as a round trip. The drive is the `demo` scenario: GNSS, then a
tunnel (dead reckoning), a collision inside it, the exit.

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary.
"""
import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
from ibb.scenario import run as scenario_run, write_outputs  # noqa: E402
from test_sim_cli import replay_quiet as replay, sim_path  # noqa: E402  (shared helpers)

KNOT_MPS = 1852.0 / 3600.0
MIN_RES_DEG = 1e-5 / 60.0  # ddmm.mmmmm: 1e-5 arc-minute
CSV_DEG = 0.5e-9           # track.csv lat/lon have 9 decimals
# GGA quality, RMC status, RMC mode per nav state (docs/outputs.md)
CODES = {"NONE": ("0", "V", "N"), "GNSS": ("1", "A", "A"), "DR": ("6", "A", "E"), "DEGRADED": ("6", "V", "E")}
FIELDS = {"GNRMC": 13, "GNGGA": 15, "GNGST": 9}


# ---------------------------------------------------------------- independent NMEA reader ----

def checksum(body):
    c = 0
    for ch in body:
        c ^= ord(ch)
    return c


def read_sentences(path):
    """Every line of track.nmea as a list of fields; checks framing, checksum and length."""
    raw = path.read_bytes()
    assert raw.endswith(b"\r\n")
    out = []
    for line in raw.split(b"\r\n")[:-1]:
        s = line.decode("ascii")
        assert len(s) + 2 <= 82, s                     # the standard's limit, CR LF included
        assert s.startswith("$") and s[-3] == "*", s
        body, ck = s[1:-3], s[-2:]
        assert ck == ck.upper() and int(ck, 16) == checksum(body), s
        fields = body.split(",")
        assert len(fields) == FIELDS[fields[0]], s
        out.append(fields)
    return out


def angle(value, hemi, deg_digits):
    if value == "":
        assert hemi == ""
        return None
    assert len(value.split(".")[0]) == deg_digits + 2 and len(value.split(".")[1]) == 5, value
    deg = int(value[:deg_digits]) + float(value[deg_digits:]) / 60.0
    assert hemi in ("NS" if deg_digits == 2 else "EW")
    return -deg if hemi in "SW" else deg


def tod_s(hhmmss):
    assert len(hhmmss) == 9 and hhmmss[6] == ".", hhmmss
    return int(hhmmss[:2]) * 3600 + int(hhmmss[2:4]) * 60 + float(hhmmss[4:])


def epochs(path):
    """(RMC, GGA, GST) triples, in file order, all three with the same time field."""
    s = read_sentences(path)
    assert len(s) % 3 == 0
    triples = [tuple(s[i:i + 3]) for i in range(0, len(s), 3)]
    for rmc, gga, gst in triples:
        assert (rmc[0], gga[0], gst[0]) == ("GNRMC", "GNGGA", "GNGST")
        assert rmc[1] == gga[1] == gst[1]
    return triples


def selected_rows(track_csv, hz):
    """The documented rule: the first nav output at or after each multiple of 1/hz s of log time."""
    period_us = round(1e6 / hz)
    rows, nxt = [], 0
    with open(track_csv, newline="") as f:
        for row in csv.DictReader(f):
            t_us = round(float(row["t_s"]) * 1e6)
            if t_us >= nxt:
                rows.append(row)
                nxt = (t_us // period_us + 1) * period_us
    return rows


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    d = tmp_path_factory.mktemp("nmea_out")
    log = d / "demo.ibb"
    write_outputs(scenario_run(name="demo", seed=2), str(log))
    out = d / "out"
    r = replay(log, out, "--nmea")
    assert r.returncode == 0, r.stderr
    return log, out


# ------------------------------------------------------------------------------------ tests ----

def test_every_sentence_matches_its_nav_output(demo):
    _, out = demo
    triples = epochs(out / "track.nmea")
    rows = selected_rows(out / "track.csv", 1.0)
    assert len(triples) == len(rows) > 100
    states = set()
    for (rmc, gga, gst), row in zip(triples, rows):
        state = row["state"]
        states.add(state)
        q, status, mode = CODES[state]
        assert (gga[6], rmc[2], rmc[12]) == (q, status, mode), (row["t_s"], gga, rmc)
        lat_g, lon_g = angle(gga[2], gga[3], 2), angle(gga[4], gga[5], 3)
        lat_r, lon_r = angle(rmc[3], rmc[4], 2), angle(rmc[5], rmc[6], 3)
        assert (lat_g, lon_g) == (lat_r, lon_r)
        if state == "NONE":
            assert lat_g is None and gga[9] == "" and rmc[7] == "" and gst[6] == ""
            continue
        # position to the sentence's resolution: half a step of 1e-5', plus the CSV's rounding
        tol = MIN_RES_DEG / 2 + CSV_DEG + 1e-12
        assert abs(lat_g - float(row["lat_deg"])) <= tol, (row["t_s"], gga)
        assert abs(lon_g - float(row["lon_deg"])) <= tol, (row["t_s"], gga)
        # altitude MSL + geoid separation is the ellipsoidal height of track.csv (0.1 m fields)
        assert gga[10] == "M" and gga[12] == "M"
        assert abs(float(gga[9]) + float(gga[11]) - float(row["h_m"])) <= 0.05 + 0.05 + 0.0005 + 1e-6
        # speed over ground in knots (3 decimals) from the NED velocity (3 decimals, m/s)
        vn, ve = float(row["vn_mps"]), float(row["ve_mps"])
        sp = math.hypot(vn, ve)
        assert abs(float(rmc[7]) * KNOT_MPS - sp) <= 0.0005 * KNOT_MPS + 0.0008 + 1e-6
        if sp >= 0.11:
            course = math.degrees(math.atan2(ve, vn)) % 360.0
            diff = (float(rmc[8]) - course + 180.0) % 360.0 - 180.0
            assert abs(diff) <= 0.005 + math.degrees(0.0008 / sp) + 1e-6, (row["t_s"], rmc)
        elif sp < 0.09:
            assert rmc[8] == ""
        # GST: 1-sigma latitude, longitude, altitude errors = the filter's sigma N, E, D
        assert gst[2:6] == ["", "", "", ""]
        for field, key in ((gst[6], "sigma_n_m"), (gst[7], "sigma_e_m"), (gst[8], "sigma_d_m")):
            assert abs(float(field) - float(row[key])) <= 0.005 + 0.0005 + 1e-6
        # satellites of the last fix in every state with a position (gpsd needs > 0), HDOP in GNSS
        assert 4 <= int(gga[7]) <= 99
        assert (gga[8] != "") is (state == "GNSS")
    # the demo drives through a tunnel: the file must show both the fix and dead reckoning
    assert {"GNSS", "DR"} <= states


def test_time_and_date_follow_the_log_at_one_hertz(demo):
    _, out = demo
    triples = epochs(out / "track.nmea")
    rows = selected_rows(out / "track.csv", 1.0)
    timed = [(float(row["t_s"]), tod_s(rmc[1]), rmc[9]) for (rmc, _, _), row in zip(triples, rows) if rmc[1]]
    assert len(timed) > 100
    # UTC minus log time stays constant to the receiver's sentence timing (tens of ms)
    offsets = [u - t for t, u, _ in timed]
    assert max(offsets) - min(offsets) < 0.1
    dates = {d for _, _, d in timed}
    assert len(dates) == 1 and len(dates.pop()) == 6
    # one epoch per second of log time, within one nav output period (10 Hz) after the whole second
    assert all(0.0 <= t - math.floor(t) < 0.1 + 1e-6 for t, _, _ in timed)
    assert all(abs((b[0] - a[0]) - 1.0) < 1e-6 for a, b in zip(timed, timed[1:]))


def test_round_trip_through_the_project_parser(demo):
    _, out = demo
    triples = epochs(out / "track.nmea")
    r = subprocess.run([str(sim_path()), "nmea", str(out / "track.nmea")], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    lines = [json.loads(ln) for ln in r.stdout.splitlines()]
    summary = lines[-1]["summary"]
    assert summary["rejected"] == 0 and summary["unknown"] == 0
    assert summary["by_type"] == {"RMC": len(triples), "GGA": len(triples), "GST": len(triples)}
    parsed = lines[:-1]
    assert len(parsed) == 3 * len(triples)
    for k, (rmc, gga, gst) in enumerate(triples):
        p_rmc, p_gga, p_gst = parsed[3 * k:3 * k + 3]
        assert (p_rmc["type"], p_gga["type"], p_gst["type"]) == ("RMC", "GGA", "GST")
        assert p_gga["talker"] == "GN"
        assert p_gga["fix_quality"] == int(gga[6])
        assert p_rmc["status_active"] is (rmc[2] == "A")
        lat = angle(gga[2], gga[3], 2)
        if lat is None:
            assert "lat_deg" not in p_gga
            continue
        # the parser keeps 1e-7 deg
        assert p_gga["lat_deg"] == pytest.approx(lat, abs=0.5e-7 + 1e-12)
        assert p_gga["lon_deg"] == pytest.approx(angle(gga[4], gga[5], 3), abs=0.5e-7 + 1e-12)
        assert p_gga["alt_msl_m"] == pytest.approx(float(gga[9]), abs=1e-9)
        assert p_rmc["speed_mps"] == pytest.approx(float(rmc[7]) * KNOT_MPS, abs=0.0005 + 1e-6)
        if rmc[1]:
            hh, mm, ss = p_gga["utc_time"].split(":")
            assert int(hh) * 3600 + int(mm) * 60 + float(ss) == pytest.approx(tod_s(gga[1]), abs=1e-6)
        assert p_gst["sigma_lat_m"] == pytest.approx(float(gst[6]), abs=0.0005)


def test_rate_option_and_default_off(demo, tmp_path):
    log, out = demo
    r = replay(log, tmp_path / "two", "--nmea-hz", "2")  # --nmea-hz implies --nmea
    assert r.returncode == 0, r.stderr
    two = epochs(tmp_path / "two" / "track.nmea")
    assert len(two) == len(selected_rows(tmp_path / "two" / "track.csv", 2.0))
    assert abs(len(two) - 2 * len(epochs(out / "track.nmea"))) <= 1
    summary = json.loads((tmp_path / "two" / "summary.json").read_text())
    assert summary["nmea"] == {"hz": 2, "epochs": len(two), "errors": 0}
    r = replay(log, tmp_path / "none")
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / "none" / "track.nmea").exists()
    assert json.loads((tmp_path / "none" / "summary.json").read_text())["nmea"] is None


@pytest.mark.parametrize("extra,needle", [
    (["--nmea-hz", "0"], "--nmea-hz"),
    (["--nmea-hz", "1x"], "--nmea-hz"),
    (["--nmea-hz", "20"], "above --track-hz"),
    (["--track-hz", "1", "--nmea-hz", "2"], "above --track-hz"),
])
def test_bad_rate_is_one_line_and_exit_2(demo, tmp_path, extra, needle):
    log, _ = demo
    r = replay(log, tmp_path / "bad", *extra)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert not (tmp_path / "bad").exists()


def test_gpsd_reads_the_dead_reckoned_track(demo):
    """gpsd's own NMEA decoder (gpsdecode, Debian package gpsd-clients; skipped when it is not
    installed) as the outside consumer the issue names: every epoch with a position becomes a 3D
    TPV at the sentence's position, dead reckoning with gpsd's status 5 (DR), and GST gives the
    sigmas."""
    exe = shutil.which("gpsdecode")
    if exe is None:
        pytest.skip("gpsdecode (gpsd-clients) not installed")
    _, out = demo
    triples = epochs(out / "track.nmea")
    r = subprocess.run([exe], stdin=open(out / "track.nmea", "rb"), capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr
    objs = [json.loads(ln) for ln in r.stdout.decode().splitlines()]
    by_time = {}
    for o in objs:
        if o["class"] == "TPV" and "time" in o:
            by_time[o["time"][11:19].replace(":", "") + "." + o["time"][20:22]] = o
    checked = {"1": 0, "6": 0}
    timed = [(rmc, gga, gst) for rmc, gga, gst in triples if gga[1] and gga[6] != "0"]
    # gpsd reports a sentence cycle once it has seen where cycles end: the very first timed epoch
    # can be absorbed into its start-up, no other may be missing
    missing = [gga[1] for _, gga, _ in timed if gga[1] not in by_time]
    assert missing in ([], [timed[0][1][1]]), missing
    for rmc, gga, gst in timed:
        tpv = by_time.get(gga[1])
        if tpv is None:
            continue
        assert tpv["mode"] == 3, (gga, tpv)
        assert tpv.get("status") == (5 if gga[6] == "6" else None), (gga, tpv)
        assert tpv["lat"] == pytest.approx(angle(gga[2], gga[3], 2), abs=1e-9)
        assert tpv["lon"] == pytest.approx(angle(gga[4], gga[5], 3), abs=1e-9)
        assert tpv["altMSL"] == pytest.approx(float(gga[9]), abs=1e-6)
        checked[gga[6]] += 1
    assert checked["1"] > 50 and checked["6"] > 30, checked
    gsts = [o for o in objs if o["class"] == "GST" and "lat" in o]
    assert len(gsts) == sum(1 for _, _, g in triples if g[6])
