"""The real u-blox captures in ../shared/data/nmea (gpsd's test logs, BSD-2-Clause; never copied into
this tree) replayed through the whole firmware: each capture's bytes become the UART records of a
native log built here, with a level IMU at rest beside them (both receivers were stationary), and
`ibb-sim replay --nmea` runs the app on it. The checks are facts a person can read in the file:
the number of GGA fixes, the first and last fix time, the date, the position inside the capture's
own coordinates, and no error line. Skipped when ../shared/data is not there (IBB_SHARED_DIR
overrides ../shared, e.g. for a git worktree that sits elsewhere).

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary.
"""
import csv
import json
import math
import os
from pathlib import Path

import pytest

from test_sim_cli import ROOT, at_rest, replay_quiet, write_imu_log

SHARED_NMEA = Path(os.environ.get("IBB_SHARED_DIR", ROOT.parent / "shared")) / "data" / "nmea"
LEAD_IN_S = 5.0   # IMU at rest before the capture's first byte (the navigator levels itself)
TAIL_S = 3.0
M_PER_DEG_LAT = 111_000.0

# What the files say (read off their GGA and RMC lines; see the '#' headers for the receivers).
CAPTURES = {
    "gr601-w.log": dict(fixes=9, first="143252.00", last="143300.00", date="241013"),
    "ublox-lea-5h.log": dict(fixes=18, first="083723.00", last="085519.00", date="210810"),
}


def capture(name):
    path = SHARED_NMEA / name
    if not path.exists():
        pytest.skip(f"{path} not present (../shared/data is optional)")
    return path


def fields(line):
    return line.split("*")[0][1:].split(",")


def tod_s(hhmmss):
    return int(hhmmss[:2]) * 3600 + int(hhmmss[2:4]) * 60 + float(hhmmss[4:])


def dm(value, hemi, deg_digits):
    deg = int(value[:deg_digits]) + float(value[deg_digits:]) / 60.0
    return -deg if hemi in "SW" else deg


def gga_fixes(text):
    """(utc 'hhmmss.ss', lat, lon) of every GGA with a fix, read here from the text."""
    out = []
    for ln in text.splitlines():
        if ln.startswith("$") and ln[3:6] == "GGA":
            f = fields(ln)
            if f[6] not in ("", "0"):
                out.append((f[1], dm(f[2], f[3], 2), dm(f[4], f[5], 3)))
    return out


def uart_records(text):
    """The capture's sentences as UART records: the receiver's UTC seconds become log time after a
    lead-in; each line 5 ms after the previous one of the same second, from 50 ms after it."""
    timed = ("RMC", "GGA", "GLL")
    lines = [ln for ln in text.splitlines() if ln.startswith("$")]
    first = next(fields(ln)[1] for ln in lines if ln[3:6] in ("RMC", "GGA"))
    t0 = tod_s(first)
    cur, k, out = t0, 0, []
    for ln in lines:
        f = fields(ln)
        stamp = f[5] if ln[3:6] == "GLL" else (f[1] if ln[3:6] in timed else "")
        if stamp and tod_s(stamp) != cur:
            cur, k = tod_s(stamp), 0
        t_us = round((LEAD_IN_S + cur - t0 + 0.05 + 0.005 * k) * 1e6)
        out.append((t_us, (ln + "\r\n").encode("ascii")))
        k += 1
    return out, t0


@pytest.fixture(scope="module", params=sorted(CAPTURES))
def replayed(request, tmp_path_factory):
    name = request.param
    text = capture(name).read_text()
    uart, t0 = uart_records(text)
    seconds = uart[-1][0] * 1e-6 + TAIL_S
    d = tmp_path_factory.mktemp(name.replace(".", "_"))
    lp = write_imu_log(d / "cap.ibb", at_rest(seconds), uart)
    r = replay_quiet(lp, d / "out", "--nmea")
    return name, text, t0, d / "out", r


def test_the_files_say_what_the_table_says(replayed):
    name, text, _, _, _ = replayed
    fx = gga_fixes(text)
    want = CAPTURES[name]
    assert (len(fx), fx[0][0], fx[-1][0]) == (want["fixes"], want["first"], want["last"])
    dates = {fields(ln)[9] for ln in text.splitlines() if ln[3:6] == "RMC"}
    assert dates == {want["date"]}


def test_every_fix_reaches_the_navigator_without_an_error_line(replayed):
    name, text, _, out, r = replayed
    assert r.returncode == 0, r.stderr
    assert r.stderr.strip() == ""  # no firmware diagnostic, no corrupted record
    s = json.loads((out / "summary.json").read_text())
    assert s["bad_records"] == 0 and s["gnss"]["rejected"] == 0
    assert s["gnss"]["sentences"] == sum(1 for ln in text.splitlines() if ln.startswith("$"))
    assert s["gnss"]["fixes"] == CAPTURES[name]["fixes"]
    assert s["nmea"]["errors"] == 0


def test_track_stays_on_the_captures_own_coordinates(replayed):
    name, text, _, out, _ = replayed
    fx = gga_fixes(text)
    lat_lo, lat_hi = min(f[1] for f in fx), max(f[1] for f in fx)
    lon_lo, lon_hi = min(f[2] for f in fx), max(f[2] for f in fx)
    margin_m = 3.0
    dlat = margin_m / M_PER_DEG_LAT
    dlon = margin_m / (M_PER_DEG_LAT * math.cos(math.radians(lat_lo)))
    with open(out / "track.csv", newline="") as f:
        rows = [row for row in csv.DictReader(f) if row["state"] != "NONE"]
    states = {row["state"] for row in rows}
    assert "GNSS" in states
    for row in rows:
        lat, lon = float(row["lat_deg"]), float(row["lon_deg"])
        assert lat_lo - dlat <= lat <= lat_hi + dlat, (name, row["t_s"], lat)
        assert lon_lo - dlon <= lon <= lon_hi + dlon, (name, row["t_s"], lon)


def test_track_nmea_carries_the_captures_date_and_times(replayed):
    name, text, t0, out, _ = replayed
    want = CAPTURES[name]
    fix_times = {tod_s(f[0]) for f in gga_fixes(text)}
    ggas = [fields(ln) for ln in (out / "track.nmea").read_text().splitlines() if ln[3:6] == "GGA"]
    rmcs = [fields(ln) for ln in (out / "track.nmea").read_text().splitlines() if ln[3:6] == "RMC"]
    assert len(ggas) == len(rmcs) and len(ggas) >= int(LEAD_IN_S + TAIL_S)
    assert {r[9] for r in rmcs if r[9]} == {want["date"]}
    gnss = [g for g in ggas if g[6] == "1"]
    assert gnss, "no epoch in GNSS state"
    for g in gnss:
        # an epoch in GNSS state lies within 1.5 s after one of the capture's fixes, and its
        # position is that of the capture to a few metres
        t = tod_s(g[1])
        assert any(0.0 <= t - ft <= 1.5 for ft in fix_times), (name, g[1])
        lat, lon = dm(g[2], g[3], 2), dm(g[4], g[5], 3)
        near = min(gga_fixes(text), key=lambda f: abs(tod_s(f[0]) - t))
        assert abs(lat - near[1]) * M_PER_DEG_LAT < 5.0 and abs(lon - near[2]) * M_PER_DEG_LAT < 5.0
    assert tod_s(gnss[0][1]) - tod_s(want["first"]) < 2.0
    assert 0.0 <= tod_s(gnss[-1][1]) - tod_s(want["last"]) <= 1.5 + 1.0
