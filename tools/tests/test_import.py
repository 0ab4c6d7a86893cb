"""tools/ibb-import: round trip through read_log and sensors.py, NMEA checked independently, and
every error path (one line on stderr, exit 2, no output file).

The synthetic IMU signals are linear in time, so linear interpolation onto the 200 Hz epochs is
exact and the expected value at every epoch comes from the formula, not from the importer's code.
"""
import datetime as dt
import functools
import math
import os
import subprocess
import sys

import numpy as np
import pytest

TOOLS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, TOOLS)

from ibb import log, sensors  # noqa: E402

IMPORT = os.path.join(TOOLS, "ibb-import")
IMU_HDR = "t_s,ax_mps2,ay_mps2,az_mps2,gx_rads,gy_rads,gz_rads"
MAG_HDR = ",mx_uT,my_uT,mz_uT"


def run_import(cwd, *args):
    return subprocess.run([sys.executable, IMPORT, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


# Linear signals of time (SI), vehicle frame.
def sig_accel(t):
    return np.stack([0.5 + 0.75 * t, -1.25 + 0.0 * t, -9.80665 + 0.1 * (t - 10)], axis=-1)


def sig_gyro(t):
    return np.stack([0.02 * t, -0.3 + 0.0 * t, 0.25 - 0.01 * t], axis=-1)


def sig_mag(t):
    return np.stack([20.0 + 0.5 * t, -5.0 + 0.0 * t, 42.0 - 0.25 * t], axis=-1)


def write_imu_csv(path, t, mag=True, extra_lines=()):
    a, g, m = sig_accel(t), sig_gyro(t), sig_mag(t)
    with open(path, "w") as f:
        f.write(IMU_HDR + (MAG_HDR if mag else "") + "\n")
        for i, ti in enumerate(t):
            row = [f"{ti:.9f}", *(f"{v:.9f}" for v in a[i]), *(f"{v:.9f}" for v in g[i])]
            if mag:
                row += [f"{v:.9f}" for v in m[i]]
            f.write(",".join(row) + "\n")
        for ln in extra_lines:
            f.write(ln + "\n")


def test_round_trip_imu_within_one_lsb(tmp_path):
    # 120 Hz, starting at an arbitrary non-zero time, not on a 5 ms grid
    t = 7.0123 + np.arange(0, 3.0, 1 / 120.0)
    write_imu_csv(tmp_path / "imu.csv", t)
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "out.ibb", "--accel-range", "4",
                   "--gyro-range", "250")
    assert r.returncode == 0, r.stderr
    d = log.read_log(tmp_path / "out.ibb")
    assert d.stats.bad_records == 0 and not d.stats.truncated
    h = d.header
    assert (h.accel_fs_g, h.gyro_fs_dps, h.mag_gain_code, h.epoch_hz) == (4, 250, 1, 200)
    assert h.flags == log.HDR_MAG_PRESENT  # no GNSS, no temperature
    assert h.mount_c_vb == log.IDENTITY_C
    # epochs at t0 + k * 5 ms in the CSV's own time base, up to the last sample
    t0_us = round(t[0] * 1e6)
    n = (round(t[-1] * 1e6) - t0_us) // 5000 + 1
    assert np.array_equal(d.imu["t_us"], t0_us + 5000 * np.arange(n))
    assert np.array_equal(d.imu["seq"], np.arange(n))
    te = d.imu["t_us"] * 1e-6
    si = sensors.counts_to_si(d.imu, h)
    a_lsb = sensors.accel_mps2_per_count(4) * 16
    g_lsb = sensors.gyro_rads_per_count(250)
    m_lsb = np.array(sensors.mag_ut_per_count(1))
    assert np.all(np.abs(si["accel"] - sig_accel(te)) <= a_lsb)
    assert np.all(np.abs(si["gyro"] - sig_gyro(te)) <= g_lsb)
    assert np.all(np.abs(si["mag"] - sig_mag(te)) <= m_lsb)
    assert np.all(d.imu["flags"] == log.IMU_ACCEL_NEW | log.IMU_GYRO_NEW | log.IMU_MAG_NEW)
    assert d.uart == []
    assert "ibb-import" in d.notes[0] and "linear interpolation" in d.notes[0]


def test_clipping_is_flagged(tmp_path):
    t = np.arange(0, 1.0, 0.005)
    with open(tmp_path / "imu.csv", "w") as f:
        f.write(IMU_HDR + "\n")
        for ti in t:
            ax = 200.0 if ti >= 0.5 else 0.0   # 20 g: beyond +-8 g
            gz = -20.0 if ti >= 0.75 else 0.0  # 1146 dps: beyond +-500 dps
            f.write(f"{ti:.3f},{ax},0,-9.80665,0,0,{gz}\n")
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "o.ibb")
    assert r.returncode == 0, r.stderr
    d = log.read_log(tmp_path / "o.ibb")
    assert d.header.flags == 0 and d.header.mag_gain_code == 0
    te = d.imu["t_us"] * 1e-6
    fl = d.imu["flags"]
    aclip = (fl & log.IMU_ACCEL_CLIP) != 0
    gclip = (fl & log.IMU_GYRO_CLIP) != 0
    assert np.array_equal(aclip, te >= 0.5)
    assert np.array_equal(gclip, te >= 0.75)
    assert np.all(d.imu["accel"][te >= 0.5, 0] == 2047 * 16)
    assert np.all(d.imu["gyro"][te >= 0.75, 2] == -32768)
    assert np.all(fl & log.IMU_MAG_NEW == 0)


def nmea_ok(sentence):
    """Independent check: '$' body '*' hh, hh = XOR of the body bytes."""
    assert sentence.startswith("$") and sentence[-3] == "*"
    body = sentence[1:-3]
    x = functools.reduce(lambda a, c: a ^ c, body.encode("ascii"), 0)
    assert int(sentence[-2:], 16) == x and sentence[-2:] == sentence[-2:].upper()
    assert len(sentence) + 2 <= 82
    return body.split(",")


def dm_to_deg(v, hemi, degw):
    deg = int(v[:degw])
    mins = float(v[degw:])
    s = -1 if hemi in "SW" else 1
    return s * (deg + mins / 60.0)


def test_gnss_nmea_round_trip(tmp_path):
    write_imu_csv(tmp_path / "imu.csv", np.arange(0.0, 4.0, 0.01), mag=False)
    fixes = [
        (1.0, 51.9259234, -4.5776456, -4.0, 10.0, 1.0, 0.5, 1.5, 3.0),
        (2.0, -33.8688197, 151.2092955, 58.25, 0.0, 0.0, 0.0, 0.8, 1.2),
        (3.25, 0.99999999, -179.9999999, 1234.5, -3.0, -4.0, 0.0, 12.0, 20.0),
    ]
    with open(tmp_path / "gnss.csv", "w") as f:
        f.write("t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,sigma_h_m,sigma_v_m\n")
        for fx in fixes:
            f.write(",".join(repr(v) for v in fx) + "\n")
    r = run_import(tmp_path, "--imu", "imu.csv", "--gnss", "gnss.csv", "--out", "g.ibb",
                   "--utc-start", "2024-02-28T23:59:58.5Z")
    assert r.returncode == 0, r.stderr
    d = log.read_log(tmp_path / "g.ibb")
    assert d.header.flags == log.HDR_GNSS_PRESENT
    assert [t for t, _ in d.uart] == [1000000, 2000000, 3250000]
    start = dt.datetime(2024, 2, 28, 23, 59, 58, 500000, tzinfo=dt.timezone.utc)
    for (t, data), fx in zip(d.uart, fixes):
        lines = data.decode("ascii").split("\r\n")
        assert lines[-1] == ""
        sent = {ln[3:6]: nmea_ok(ln) for ln in lines[:-1]}
        assert [ln[1:6] for ln in lines[:-1]] == ["GPRMC", "GPVTG", "GPGGA", "GPGST"]
        utc = start + dt.timedelta(seconds=fx[0])
        hms = utc.strftime("%H%M%S.") + f"{utc.microsecond // 10000:02d}"
        gga, rmc, vtg, gst = sent["GGA"], sent["RMC"], sent["VTG"], sent["GST"]
        assert gga[1] == hms and rmc[1] == hms and gst[1] == hms
        assert rmc[9] == utc.strftime("%d%m%y")
        assert rmc[2] == "A" and gga[6] == "1"
        for f_ in (gga[2:6], rmc[3:7]):
            assert dm_to_deg(f_[0], f_[1], 2) == pytest.approx(fx[1], abs=1e-5 / 60 * 0.51)
            assert dm_to_deg(f_[2], f_[3], 3) == pytest.approx(fx[2], abs=1e-5 / 60 * 0.51)
        assert float(gga[9]) == pytest.approx(fx[3], abs=0.05) and gga[10] == "M"
        assert float(gga[11]) == 0.0  # geoid separation 0: h_m written as the altitude
        speed = math.hypot(fx[4], fx[5])
        assert float(rmc[7]) == pytest.approx(speed / 0.514444, abs=1e-3)
        assert float(vtg[7]) == pytest.approx(speed * 3.6, abs=1e-3)
        if speed > 0:
            course = math.degrees(math.atan2(fx[5], fx[4])) % 360
            assert float(rmc[8]) == pytest.approx(course, abs=0.006) and vtg[1] == rmc[8]
        else:
            assert rmc[8] == "" and vtg[1] == ""
        assert float(gst[6]) == pytest.approx(fx[7], abs=0.005)
        assert float(gst[7]) == pytest.approx(fx[7], abs=0.005)
        assert float(gst[8]) == pytest.approx(fx[8], abs=0.005)
    # the last fix crosses midnight into 29 February 2024
    assert nmea_ok(d.uart[1][1].decode().split("\r\n")[0])[9] == "290224"
    # UART records sit among the IMU epochs by time
    offs = log.scan_frames((tmp_path / "g.ibb").read_bytes())
    kinds = [(ty, int.from_bytes((tmp_path / "g.ibb").read_bytes()[ps:ps + 8], "little"))
             for _, ty, ps, _ in offs if ty in (2, 3)]
    ts = [t for _, t in kinds]
    assert ts == sorted(ts)


def test_gnss_without_optional_columns(tmp_path):
    write_imu_csv(tmp_path / "imu.csv", np.arange(0.0, 1.0, 0.01), mag=False)
    (tmp_path / "gnss.csv").write_text("t_s,lat_deg,lon_deg,h_m\n0.5,10.0,20.0,30.0\n")
    r = run_import(tmp_path, "--imu", "imu.csv", "--gnss", "gnss.csv", "--out", "g.ibb")
    assert r.returncode == 0, r.stderr
    d = log.read_log(tmp_path / "g.ibb")
    lines = d.uart[0][1].decode().split("\r\n")[:-1]
    assert [ln[1:6] for ln in lines] == ["GPRMC", "GPGGA"]
    rmc = nmea_ok(lines[0])
    assert rmc[1] == "000000.50" and rmc[9] == "010120"  # default --utc-start 2020-01-01
    assert rmc[7] == "" and rmc[8] == ""
    nmea_ok(lines[1])


def test_help_documents_defaults(tmp_path):
    r = run_import(tmp_path, "--help")
    assert r.returncode == 0
    text = " ".join(r.stdout.split())
    assert "default 2020-01-01T00:00:00Z" in text and "by linear interpolation" in text
    assert "geoid separation 0" in text and "t = t0 + k * 5 ms" in text


def test_script_is_executable_with_shebang():
    assert os.access(IMPORT, os.X_OK)
    with open(IMPORT) as f:
        assert f.readline().strip() == "#!/usr/bin/env python3"


# ---- errors -----------------------------------------------------------------------------------

def good_rows(n=20, dt_s=0.01, t0=0.0):
    return [f"{t0 + i * dt_s:.4f},0,0,-9.8,0,0,0" for i in range(n)]


IMU_CASES = [
    # (csv lines, expected message after "ibb-import: ")
    ([IMU_HDR] + good_rows(15) + ["0.1500,0,abc,-9.8,0,0,0"],
     "imu.csv:17: column ay_mps2: not a number 'abc'"),
    ([IMU_HDR] + good_rows(3) + ["0.0300,0,0,nan,0,0,0"],
     "imu.csv:5: column az_mps2: not a finite number 'nan'"),
    ([IMU_HDR, "-0.01,0,0,-9.8,0,0,0"] + good_rows(3),
     "imu.csv:2: column t_s: negative time -0.01"),
    ([IMU_HDR] + good_rows(3) + ["0.0200,0,0,-9.8,0,0,0"],
     "imu.csv:5: column t_s: time 0.02 does not increase (previous 0.02)"),
    ([IMU_HDR] + good_rows(3) + ["0.0500,0,0,-9.8,0,0,0"],
     "imu.csv:5: column t_s: 0.03 s after the previous sample: rate below 50 Hz"),
    ([IMU_HDR] + good_rows(3, dt_s=0.025),
     "imu.csv:3: column t_s: 0.025 s after the previous sample: rate below 50 Hz"),
    (["t_s,ax_mps2,ay_mps2,az_mps2,gx_rads,gy_rads"] + ["0,0,0,0,0,0"],
     "imu.csv:1: missing column gz_rads"),
    ([IMU_HDR + ",mx_uT"] + ["0,0,0,0,0,0,0,0"],
     "imu.csv:1: column mx_uT needs my_uT,mz_uT as well"),
    ([IMU_HDR + ",speed"] + ["0,0,0,0,0,0,0,0"],
     "imu.csv:1: unknown column 'speed'"),
    ([IMU_HDR] + good_rows(2) + ["0.02,0,0,-9.8,0,0"],
     "imu.csv:4: expected 7 columns, got 6"),
    ([IMU_HDR],
     "imu.csv: no data rows"),
    ([],
     "imu.csv: empty file (no header line)"),
    ([IMU_HDR, "0,0,0,-9.8,0,0,0"],
     "imu.csv: needs at least 2 samples"),
]


@pytest.mark.parametrize("lines,msg", IMU_CASES, ids=[c[1].split(": ", 1)[-1][:30] for c in IMU_CASES])
def test_imu_errors(tmp_path, lines, msg):
    (tmp_path / "imu.csv").write_text("\n".join(lines) + ("\n" if lines else ""))
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "out.ibb")
    assert r.returncode == 2
    err = r.stderr.strip()
    assert "\n" not in err
    assert err.startswith("ibb-import: " + msg), err
    assert os.listdir(tmp_path) == ["imu.csv"]  # no output, no .part


GNSS_CASES = [
    (["t_s,lat_deg,lon_deg,h_m", "0.1,91.0,0,0"], "gnss.csv:2: column lat_deg: 91.0 is outside -90..90"),
    (["t_s,lat_deg,lon_deg,h_m", "0.1,0,-181,0"], "gnss.csv:2: column lon_deg: -181.0 is outside -180..180"),
    (["t_s,lat_deg,lon_deg,h_m", "0.2,0,0,0", "0.1,0,0,0"],
     "gnss.csv:3: column t_s: time 0.1 does not increase (previous 0.2)"),
    (["t_s,lat_deg,lon_deg,h_m,sigma_h_m", "0.1,0,0,0,1"], "gnss.csv:1: column sigma_h_m needs sigma_v_m as well"),
    (["t_s,lat_deg,lon_deg,h_m,sigma_h_m,sigma_v_m", "0.1,0,0,0,-1,1"],
     "gnss.csv:2: column sigma_h_m: negative sigma -1.0"),
    (["t_s,lat_deg,lon_deg,h_m", "0.1,0,x1,0"], "gnss.csv:2: column lon_deg: not a number 'x1'"),
]


@pytest.mark.parametrize("lines,msg", GNSS_CASES, ids=[c[1].split(": ", 1)[-1][:30] for c in GNSS_CASES])
def test_gnss_errors(tmp_path, lines, msg):
    (tmp_path / "imu.csv").write_text("\n".join([IMU_HDR] + good_rows()) + "\n")
    (tmp_path / "gnss.csv").write_text("\n".join(lines) + "\n")
    r = run_import(tmp_path, "--imu", "imu.csv", "--gnss", "gnss.csv", "--out", "out.ibb")
    assert r.returncode == 2
    err = r.stderr.strip()
    assert "\n" not in err and err.startswith("ibb-import: " + msg), err
    assert sorted(os.listdir(tmp_path)) == ["gnss.csv", "imu.csv"]


def test_other_errors_leave_existing_output_alone(tmp_path):
    (tmp_path / "imu.csv").write_text("\n".join([IMU_HDR] + good_rows()) + "\n")
    (tmp_path / "out.ibb").write_bytes(b"previous")
    r = run_import(tmp_path, "--imu", "missing.csv", "--out", "out.ibb")
    assert r.returncode == 2 and r.stderr.strip().startswith("ibb-import: missing.csv: cannot open")
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "out.ibb", "--utc-start", "yesterday")
    assert r.returncode == 2 and "--utc-start: not an ISO 8601 time 'yesterday'" in r.stderr
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "out.ibb", "--accel-range", "3")
    assert r.returncode == 2 and "--accel-range" in r.stderr
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "no/such/dir/out.ibb")
    assert r.returncode == 2 and "cannot write" in r.stderr and "\n" not in r.stderr.strip()
    assert (tmp_path / "out.ibb").read_bytes() == b"previous"
    assert sorted(os.listdir(tmp_path)) == ["imu.csv", "out.ibb"]
    # and a good run replaces it
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "out.ibb")
    assert r.returncode == 0 and log.read_log(tmp_path / "out.ibb").imu.shape[0] == 39


def test_comments_and_blank_lines_are_skipped_and_counted(tmp_path):
    lines = ["# exported by some logger", IMU_HDR, ""] + good_rows(3) + ["", "0.0300,0,q,-9.8,0,0,0"]
    (tmp_path / "imu.csv").write_text("\n".join(lines) + "\n")
    r = run_import(tmp_path, "--imu", "imu.csv", "--out", "out.ibb")
    assert r.returncode == 2
    assert r.stderr.strip() == "ibb-import: imu.csv:8: column ay_mps2: not a number 'q'"


def test_gnss_delay_moves_the_records_not_the_utc(tmp_path):
    write_imu_csv(tmp_path / "imu.csv", np.arange(0.0, 4.0, 0.01), mag=False)
    (tmp_path / "gnss.csv").write_text("t_s,lat_deg,lon_deg,h_m\n1.0,10.0,20.0,30.0\n2.5,10.0,20.0,30.0\n")
    r = run_import(tmp_path, "--imu", "imu.csv", "--gnss", "gnss.csv", "--out", "g.ibb", "--gnss-delay-s", "0.3")
    assert r.returncode == 0, r.stderr
    d = log.read_log(tmp_path / "g.ibb")
    assert [t for t, _ in d.uart] == [1300000, 2800000]
    assert [nmea_ok(b.decode().split("\r\n")[0])[1] for _, b in d.uart] == ["000001.00", "000002.50"]
    for bad in ("-0.1", "2.5", "x", "nan"):
        r = run_import(tmp_path, "--imu", "imu.csv", "--gnss", "gnss.csv", "--out", "h.ibb", "--gnss-delay-s", bad)
        assert r.returncode == 2 and r.stderr.strip() == f"ibb-import: --gnss-delay-s: expected seconds in 0..2, " \
                                                         f"got {bad!r}", r.stderr
    assert not (tmp_path / "h.ibb").exists()


# ---- end to end: generated IMU + GNSS CSV -> ibb-import -> ibb-sim replay -> ibb-eval ------------

def test_imported_drive_replays_to_the_generators_truth(tmp_path):
    """The `demo` scenario's sensor readings (SI, before quantization) and valid GNSS fixes written
    as the two CSVs a foreign recording would give, imported, replayed and scored by ibb-eval
    against the generator's truth; the scenario's own native log is replayed beside it as the
    reference. Figures at seed 4: imported p95 6.1 m (native 5.9 m) with --gnss-delay-s 0.3;
    12.4 m without the delay (the firmware then compensates a receiver latency the CSV does not have)."""
    from ibb.scenario import run as scenario_run, write_outputs
    res = scenario_run(name="demo", seed=4)
    native = tmp_path / "native.ibb"
    write_outputs(res, str(native))
    rd = res.reads
    assert np.allclose(np.diff(rd["t_s"]), 0.005)  # 200 Hz: the importer's resampling is the identity
    imu = np.column_stack([rd["t_s"], rd["accel"], rd["gyro"], rd["mag"]])
    np.savetxt(tmp_path / "imu.csv", imu, delimiter=",", comments="",
               header=IMU_HDR + MAG_HDR, fmt=["%.6f"] + ["%.6f"] * 3 + ["%.8f"] * 3 + ["%.4f"] * 3)
    fixes = [f for f in res.fixes if f.valid]
    g = np.array([(f.t_s, f.lat_deg, f.lon_deg, f.h_m, f.vn, f.ve, f.vd,
                   math.sqrt((f.sig_n ** 2 + f.sig_e ** 2) / 2), f.sig_d) for f in fixes])
    np.savetxt(tmp_path / "gnss.csv", g, delimiter=",", comments="",
               header="t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,sigma_h_m,sigma_v_m",
               fmt=["%.3f", "%.9f", "%.9f", "%.3f", "%.3f", "%.3f", "%.3f", "%.3f", "%.3f"])
    utc0 = res.info["gnss"]["utc_start"]
    r = run_import(tmp_path, "--imu", "imu.csv", "--gnss", "gnss.csv", "--out", "imp.ibb", "--utc-start", utc0,
                   "--gnss-delay-s", "0.3")
    assert r.returncode == 0, r.stderr

    def replay_and_eval(lp, name):
        out = tmp_path / name
        from test_sim_cli import replay_quiet  # the shared ibb-sim runner (fails clearly if unbuilt)
        rr = replay_quiet(lp, out)
        assert rr.returncode == 0, rr.stderr
        ev = subprocess.run([sys.executable, os.path.join(TOOLS, "ibb-eval"), "--run", str(out), "--truth",
                             f"{native}.truth.csv", "--events-truth", f"{native}.events.csv", "--json"],
                            capture_output=True, text=True, timeout=120)
        assert ev.returncode == 0, ev.stderr
        import json
        return json.loads(ev.stdout), json.loads((out / "summary.json").read_text())

    imp, imp_sum = replay_and_eval(tmp_path / "imp.ibb", "imp")
    nat, _ = replay_and_eval(native, "nat")
    assert imp_sum["gnss"]["fixes"] == len(fixes) and imp_sum["gnss"]["rejected"] == 0
    assert imp_sum["bad_records"] == 0
    nav = imp["navigation"]
    assert nav["epochs_compared"] > 1400 and nav["state_epochs"]["DR"] > 300  # the tunnel is dead-reckoned
    h = nav["horizontal_m"]
    assert h["p95"] < 8.0 and h["max"] < 15.0
    assert h["p95"] < nat["navigation"]["horizontal_m"]["p95"] + 1.0
    assert nav["by_state"]["DR"]["horizontal_m"]["p95"] < 10.0
    det = imp["detection"]
    assert (det["true_positives"], det["missed"], det["false_alarms"]) == (1, 0, 0)
    assert det["matches"][0]["delta_v_error_kmh"] < 1.5
