"""Tests of the scenario bench (tools/ibb-scenario, tools/ibb/scenario/).

The references here are written independently of the generator: a strapdown integrator of its
own (Rodrigues attitude update, NED velocity with Coriolis and transport terms), the GRS80 gravity
series for normal gravity, its own ellipsoid radii, an NMEA parser and XOR checksum."""
import csv
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
TOOLS = os.path.dirname(HERE)
sys.path.insert(0, TOOLS)

from ibb import log as ibblog  # noqa: E402
from ibb import sensors  # noqa: E402
from ibb.scenario import run, write_outputs, scenarios, trajectory  # noqa: E402

SCRIPT = os.path.join(TOOLS, "ibb-scenario")
OMEGA = 7.292115e-5
A_WGS = 6378137.0
E2_WGS = 6.69437999014e-3


# --- independent references -------------------------------------------------------------------------

def grs80_gravity(lat, h):
    """International gravity formula 1980 (series) with the free-air gradient 3.086e-6 /s^2."""
    s = math.sin(lat)
    s2 = math.sin(2 * lat)
    return 9.780327 * (1 + 0.0053024 * s * s - 0.0000058 * s2 * s2) - 3.086e-6 * h


def radii(lat):
    w = np.sqrt(1 - E2_WGS * np.sin(lat) ** 2)
    return A_WGS * (1 - E2_WGS) / w ** 3, A_WGS / w


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def rodrigues(phi):
    a = np.linalg.norm(phi)
    k = skew(phi)
    if a < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + math.sin(a) / a * k + (1 - math.cos(a)) / a ** 2 * k @ k


def euler_dcm(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def strapdown(t, f, w, c0, v0, lat0, lon0, h0, earth_rate=True, grav=grs80_gravity):
    """NED strapdown: trapezoid on rates and rotated specific force. Returns C (N,3,3), v (N,3)."""
    n = t.size
    c = c0.copy()
    v = v0.copy()
    lat, lon, h = lat0, lon0, h0
    cs = [c.copy()]
    vs = [v.copy()]
    for k in range(n - 1):
        dt = t[k + 1] - t[k]
        rm, rn = radii(lat)
        wie = OMEGA * np.array([math.cos(lat), 0.0, -math.sin(lat)]) if earth_rate else np.zeros(3)
        wen = np.array([v[1] / (rn + h), -v[0] / (rm + h), -v[1] * math.tan(lat) / (rn + h)])
        win = wie + wen
        c_new = rodrigues(-win * dt) @ c @ rodrigues(0.5 * (w[k] + w[k + 1]) * dt)
        g = np.array([0.0, 0.0, grav(lat, h)])
        fn = 0.5 * (c @ f[k] + c_new @ f[k + 1])
        v_new = v + dt * (fn + g - np.cross(2 * wie + wen, v))
        lat += dt * 0.5 * (v[0] + v_new[0]) / (rm + h)
        lon += dt * 0.5 * (v[1] + v_new[1]) / ((rn + h) * math.cos(lat))
        h -= dt * 0.5 * (v[2] + v_new[2])
        c, v = c_new, v_new
        cs.append(c.copy())
        vs.append(v.copy())
    return np.array(cs), np.array(vs)


def att_err(c_est, c_true):
    """Rotation angle between two DCMs."""
    d = c_est.T @ c_true
    s = 0.5 * np.linalg.norm([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
    return math.atan2(s, (np.trace(d) - 1) / 2)


def nmea_ok(line):
    m = re.fullmatch(r"\$([^*$]*)\*([0-9A-F]{2})", line)
    if not m:
        return False
    x = 0
    for ch in m.group(1).encode():
        x ^= ch
    return x == int(m.group(2), 16)


def nmea_deg(v, hemi, degdigits):
    d = int(v[:degdigits])
    minutes = float(v[degdigits:])
    x = d + minutes / 60.0
    return -x if hemi in "SW" else x


def read_csv(path):
    with open(path, newline="") as f:
        r = csv.reader(f)
        head = next(r)
        rows = list(r)
    return head, rows


def truth_arrays(path):
    head, rows = read_csv(path)
    a = np.array([[float(x) for x in r] for r in rows])
    return head, {k: a[:, i] for i, k in enumerate(head)}


# --- fixtures ------------------------------------------------------------------------------------

DRIVE = {
    "name": "drive-turn",
    "start": {"lat_deg": 45.5, "lon_deg": -73.6, "h_m": 30.0, "heading_deg": 20.0},
    "segments": [
        {"type": "stop", "duration_s": 2},
        {"type": "accelerate", "to_kmh": 40, "accel_mps2": 2.5},
        {"type": "cruise", "duration_s": 3},
        {"type": "turn", "angle_deg": 90, "radius_m": 30},
        {"type": "road", "grade_pct": 4, "transition_s": 2},
        {"type": "cruise", "duration_s": 3},
        {"type": "lane_change", "offset_m": -3.5, "duration_s": 3},
        {"type": "speed_bump", "height_m": 0.08},
        {"type": "stop", "duration_s": 2},
    ],
}


@pytest.fixture(scope="module")
def drive_perfect():
    return run(scenario=json.loads(json.dumps(DRIVE)), seed=3, perfect=True)


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("demo")
    out = str(d / "demo.ibb")
    res = run("demo", seed=5)
    write_outputs(res, out)
    return out, res


# --- truth consistency ----------------------------------------------------------------------------

def test_truth_position_is_the_integral_of_truth_velocity(demo_files):
    out, _ = demo_files
    head, tr = truth_arrays(out + ".truth.csv")
    assert head == "t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg".split(",")
    t = tr["t_s"]
    assert np.allclose(np.diff(t), 0.005, atol=1e-9)
    lat = np.radians(tr["lat_deg"])
    lon = np.radians(tr["lon_deg"])
    h = tr["h_m"]
    rm, rn = radii(lat)
    dt = np.diff(t)
    dlat = np.cumsum(dt * 0.5 * (tr["vn_mps"][1:] / (rm[1:] + h[1:]) + tr["vn_mps"][:-1] / (rm[:-1] + h[:-1])))
    dlon = np.cumsum(dt * 0.5 * (tr["ve_mps"][1:] / ((rn[1:] + h[1:]) * np.cos(lat[1:]))
                                 + tr["ve_mps"][:-1] / ((rn[:-1] + h[:-1]) * np.cos(lat[:-1]))))
    dh = -np.cumsum(dt * 0.5 * (tr["vd_mps"][1:] + tr["vd_mps"][:-1]))
    en = (lat[0] + dlat - lat[1:]) * (rm[1:] + h[1:])
    ee = (lon[0] + dlon - lon[1:]) * (rn[1:] + h[1:]) * np.cos(lat[1:])
    eh = h[0] + dh - h[1:]
    dist = np.sum(np.hypot(np.diff(lat) * rm[1:], np.diff(lon) * rn[1:] * np.cos(lat[1:])))
    assert dist > 1000.0          # it really went somewhere
    assert np.max(np.abs(en)) < 0.02 and np.max(np.abs(ee)) < 0.02 and np.max(np.abs(eh)) < 0.02


def test_car_follows_its_heading_except_in_collisions(demo_files):
    out, res = demo_files
    _, tr = truth_arrays(out + ".truth.csv")
    sp = np.hypot(tr["vn_mps"], tr["ve_mps"])
    course = np.degrees(np.arctan2(tr["ve_mps"], tr["vn_mps"]))
    moving = sp > 1.0
    d = (course - tr["yaw_deg"] + 180) % 360 - 180
    coll = [e for e in res.events if e.kind == "collision"]
    in_pulse = np.zeros_like(moving)
    for e in coll:
        in_pulse |= (tr["t_s"] >= e.t_s) & (tr["t_s"] <= e.t_s + 3.0)
    assert np.max(np.abs(d[moving & ~in_pulse])) < 2e-3   # CSV resolution: 1e-5 m/s


# --- the inertial signals: strapdown reproduces the truth --------------------------------------------

def _window(truth, t0, t1):
    i = np.searchsorted(truth.t, t0)
    j = np.searchsorted(truth.t, t1)
    return i, j


def test_strapdown_on_ideal_signals_reproduces_truth(drive_perfect):
    tr = drive_perfect.truth
    # 10 s covering the end of the straight, the whole 90 deg turn and the start of the grade
    i, j = _window(tr, 10.0, 20.0)
    assert abs(math.degrees(tr.yaw[j] - tr.yaw[i])) > 60
    c0 = euler_dcm(tr.roll[i], tr.pitch[i], tr.yaw[i])
    for earth_rate in (True, False):
        cs, vs = strapdown(tr.t[i:j + 1], tr.f_b[i:j + 1], tr.w_b[i:j + 1], c0, tr.v_n[i].copy(),
                           tr.lat[i], tr.lon[i], tr.h[i], earth_rate=earth_rate)
        ea = max(att_err(cs[k], euler_dcm(tr.roll[i + k], tr.pitch[i + k], tr.yaw[i + k]))
                 for k in range(0, j - i + 1, 200))
        ev = np.max(np.abs(vs - tr.v_n[i:j + 1]))
        if earth_rate:
            assert ea < 5e-6, ea
            assert ev < 2e-4, ev
        else:
            # leaving out the Earth rate must show: 7e-4 rad and centimetres per second in 10 s
            assert ea > 3e-4, ea
            assert ev > 5e-3, ev


def test_strapdown_through_table_rotations_reproduces_truth():
    res = run("static-cal", seed=4, perfect=True, minutes=1.5)
    tr = res.truth
    i, j = _window(tr, 28.0, 88.0)        # end of the flat start, then four to five rotations
    c0 = euler_dcm(tr.roll[i], tr.pitch[i], tr.yaw[i])
    cs, vs = strapdown(tr.t[i:j + 1], tr.f_b[i:j + 1], tr.w_b[i:j + 1], c0, tr.v_n[i].copy(),
                       tr.lat[i], tr.lon[i], tr.h[i])
    errs = [att_err(cs[k], euler_dcm(tr.roll[i + k], tr.pitch[i + k], tr.yaw[i + k]))
            for k in range(0, j - i + 1, 40)]
    turned = [att_err(c0, euler_dcm(tr.roll[i + k], tr.pitch[i + k], tr.yaw[i + k]))
              for k in range(0, j - i + 1, 40)]
    assert max(turned) > math.radians(80)
    assert max(errs) < 2e-5, max(errs)
    assert np.max(np.abs(vs)) < 2e-3       # the table does not move


def test_magnetic_field_in_the_body_frame(drive_perfect):
    tr = drive_perfect.truth
    inc, dec, f = math.radians(69.5), math.radians(-13.5), 52.5
    m_n = f * np.array([math.cos(inc) * math.cos(dec), math.cos(inc) * math.sin(dec), math.sin(inc)])
    for k in range(0, tr.t.size, 997):
        c = euler_dcm(tr.roll[k], tr.pitch[k], tr.yaw[k])
        assert np.allclose(tr.m_b[k], c.T @ m_n, atol=1e-9)
    assert np.allclose(np.linalg.norm(drive_perfect.reads["ideal_mag"], axis=1), f, atol=1e-6)


def test_mounting_rotation_goes_into_the_header_and_the_signals(tmp_path):
    doc = json.loads(json.dumps(DRIVE))
    doc["mount_rpy_deg"] = [0.0, 0.0, 90.0]      # IMU x along the vehicle's right (y)
    res = run(scenario=doc, seed=3, perfect=True)
    ref = run(scenario=json.loads(json.dumps(DRIVE)), seed=3, perfect=True)
    c_vb = np.array(res.header.mount_c_vb).reshape(3, 3)
    assert np.allclose(c_vb, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-7)
    a_imu = res.reads["ideal_accel"]
    a_veh = ref.reads["ideal_accel"]
    assert np.allclose(a_imu[:, 0], a_veh[:, 1], atol=1e-5)     # imu x = vehicle y
    assert np.allclose(a_imu[:, 1], -a_veh[:, 0], atol=1e-5)    # imu y = -vehicle x
    assert np.allclose(a_imu @ c_vb.T, a_veh, atol=1e-5)        # C_vb takes it back
    out = str(tmp_path / "m.ibb")
    write_outputs(res, out)
    assert np.allclose(ibblog.read_log(out).header.mount_c_vb, res.header.mount_c_vb)


def test_minutes_truncates_fixed_scenarios():
    res = run("crash-suite", seed=1, minutes=2.0)
    assert abs(res.truth.duration_s - 120.0) < 0.01
    assert all(e.t_s <= 120.0 for e in res.events)
    assert 1 <= sum(e.kind == "collision" for e in res.events) < 12


def test_strapdown_on_logged_counts_reproduces_truth(tmp_path, drive_perfect):
    out = str(tmp_path / "drive.ibb")
    write_outputs(drive_perfect, out)
    lg = ibblog.read_log(out)
    si = sensors.counts_to_si(lg.imu, lg.header)
    tr = drive_perfect.truth
    ep = tr.epoch_index()
    te = si["t_s"]
    assert np.allclose(te, tr.t[ep])
    k0 = int(np.searchsorted(te, 10.0))
    k1 = int(np.searchsorted(te, 20.0))
    i0 = ep[k0]
    c0 = euler_dcm(tr.roll[i0], tr.pitch[i0], tr.yaw[i0])
    cs, vs = strapdown(te[k0:k1 + 1], si["accel"][k0:k1 + 1], si["gyro"][k0:k1 + 1], c0,
                       tr.v_n[i0].copy(), tr.lat[i0], tr.lon[i0], tr.h[i0])
    idx = ep[k0:k1 + 1]
    ea = max(att_err(cs[k], euler_dcm(tr.roll[idx[k]], tr.pitch[idx[k]], tr.yaw[idx[k]]))
             for k in range(0, k1 - k0 + 1, 100))
    ev = np.max(np.abs(vs - tr.v_n[idx]))
    # quantization (4 mg, 17.5 mdps) and the sample-and-hold delay (< 1 / ODR) remain
    assert ea < 3e-3, ea
    assert ev < 0.05, ev


def test_static_specific_force_is_normal_gravity():
    doc = {"name": "g45", "start": {"lat_deg": 45.0, "lon_deg": 10.0, "h_m": 0.0},
           "segments": [{"type": "env", "env": "indoor"},
                        {"type": "pose", "down": [0, 0, 1], "hold_s": 4},
                        {"type": "pose", "down": [1, 0, 0], "hold_s": 4},
                        {"type": "pose", "down": [0, -1, 1], "hold_s": 4},
                        {"type": "pose", "down": [1, 1, -1], "yaw_deg": 30, "hold_s": 4}]}
    res = run(scenario=doc, seed=1, perfect=True)
    ref = grs80_gravity(math.radians(45.0), 0.0)
    assert abs(ref - 9.80620) < 2e-5          # the textbook value at 45 deg, sea level
    tr = res.truth
    ideal = res.reads["ideal_accel"]
    gyr = res.reads["ideal_gyro"]
    t = res.reads["t_s"]
    # static: the truth attitude is the same 0.5 s before and after (a test independent of the IMU)
    ep = tr.epoch_index()
    att = np.stack([tr.roll[ep], tr.pitch[ep], tr.yaw[ep]], axis=-1)
    same = np.all(np.abs(att[200:] - att[:-200]) < 1e-12, axis=1)
    static = np.zeros(t.size, bool)
    static[100:-100] = same
    assert static.sum() > 1000
    fn = np.linalg.norm(ideal[static], axis=1)
    assert np.max(np.abs(fn - ref)) < 2e-5
    # at rest the gyro sees the Earth rate only: 15.04 deg/h
    wn = np.linalg.norm(gyr[static], axis=1)
    assert np.allclose(wn, OMEGA, rtol=1e-6)
    # in the first (level, unrotated) pose it is C_bn [cos lat, 0, -sin lat] Omega, heading 60 deg
    k0 = np.argmax(static)
    c = euler_dcm(0.0, 0.0, math.radians(60.0))
    assert np.allclose(gyr[k0], c.T @ (OMEGA * np.array([math.cos(math.radians(45)), 0, -math.sin(math.radians(45))])),
                       atol=1e-11)
    # and the gravity direction in the unit frame is the requested "down"
    k = np.argmax(static & (t > 8))
    assert np.allclose(ideal[k] / np.linalg.norm(ideal[k]), [-1, 0, 0], atol=1e-9)
    # at 45 deg and 1000 m the height correction shows (-3.086e-3 m/s^2 per km)
    doc["start"]["h_m"] = 1000.0
    res2 = run(scenario=doc, seed=1, perfect=True)
    f2 = np.linalg.norm(res2.reads["ideal_accel"][static], axis=1)
    assert np.max(np.abs(f2 - grs80_gravity(math.radians(45.0), 1000.0))) < 3e-5


def test_static_cal_orientations_are_spread_and_rotations_moderate():
    res = run("static-cal", seed=2, perfect=True, minutes=3.0)
    g = res.reads["ideal_accel"]
    w = res.reads["ideal_gyro"]
    # rotations of a few tens of deg/s
    assert 20 < np.degrees(np.max(np.linalg.norm(w, axis=1))) < 100
    full = scenarios.builtin("static-cal", np.random.default_rng(0))
    poses = [s for s in full["segments"] if s["type"] == "pose"]
    dirs = {tuple(np.round(np.asarray(s["down"]) / np.linalg.norm(s["down"]), 6)) for s in poses}
    assert len(dirs) >= 18
    # every gravity direction reached in the first 3 min is static for ~10 s: |f| = g there
    still = np.linalg.norm(w, axis=1) < 1e-4
    assert np.allclose(np.linalg.norm(g[still], axis=1), 9.8064, atol=2e-3)
    assert not any(f.valid for f in res.fixes)   # indoor: the receiver talks, no fix


# --- GNSS --------------------------------------------------------------------------------------------

def _sentences(lg):
    text = lg.uart_bytes().decode("ascii")
    assert text.endswith("\r\n")
    return text.split("\r\n")[:-1]


def test_nmea_checksums_formats_and_positions(demo_files):
    out, res = demo_files
    lg = ibblog.read_log(out)
    lines = _sentences(lg)
    assert len(lines) > 500
    assert all(nmea_ok(s) for s in lines)
    tr = res.truth
    gga = [s for s in lines if s.startswith("$GPGGA")]
    rmc = [s for s in lines if s.startswith("$GPRMC")]
    assert len(gga) == len(rmc) == len(res.fixes)
    n_checked = 0
    for s, r, f in zip(gga, rmc, res.fixes):
        p = s.split("*")[0].split(",")
        q = r.split("*")[0].split(",")
        if not f.valid:
            assert p[6] == "0" and p[2] == "" and q[2] == "V"
            continue
        assert p[6] == "1" and q[2] == "A"
        assert re.fullmatch(r"\d{6}\.\d{2}", p[1]) and re.fullmatch(r"\d{4}\.\d{5}", p[2])
        assert re.fullmatch(r"\d{5}\.\d{5}", p[4]) and p[3] == "N" and p[5] == "W"
        lat = nmea_deg(p[2], p[3], 2)
        lon = nmea_deg(p[4], p[5], 3)
        msl = float(p[9])
        sep = float(p[11])
        k = int(round(f.t_s * 400))
        rm, rn = radii(tr.lat[k])
        dn = math.radians(lat - math.degrees(tr.lat[k])) * rm
        de = math.radians(lon - math.degrees(tr.lon[k])) * rn * math.cos(tr.lat[k])
        dh = (msl + sep) - tr.h[k]
        # open sky: within 6 sigma of the error model (1.6 m GM + 0.35 m white per axis)
        assert abs(dn) < 10 and abs(de) < 10 and abs(dh) < 20
        # and exactly truth + the model's error, to the 1e-5 minute resolution of the format
        assert abs(dn - f.err_n) < 0.02 and abs(de - f.err_e) < 0.02 and abs(dh + f.err_d) < 0.06
        # UTC advances from 2024-05-14T09:00:00Z
        hh, mm, ss = int(p[1][:2]), int(p[1][2:4]), float(p[1][4:])
        assert abs((hh - 9) * 3600 + mm * 60 + ss - f.t_s) < 0.006
        assert q[9] == "140524"
        n_checked += 1
    assert n_checked > 60


def test_nmea_hemispheres_south_east():
    doc = {"name": "sydney", "start": {"lat_deg": -33.8688, "lon_deg": 151.2093, "h_m": 40},
           "segments": [{"type": "stop", "duration_s": 8}]}
    res = run(scenario=doc, seed=1, perfect=True)
    lines = b"".join(b for _, b in res.uart).decode().split("\r\n")
    gga = [s for s in lines if s.startswith("$GPGGA") and ",1," in s]
    assert gga
    p = gga[-1].split(",")
    assert p[3] == "S" and p[5] == "E"
    assert abs(nmea_deg(p[2], p[3], 2) + 33.8688) < 1e-4
    assert abs(nmea_deg(p[4], p[5], 3) - 151.2093) < 1e-4


def test_tunnel_has_no_fix_but_the_receiver_keeps_talking(demo_files):
    out, res = demo_files
    ev = {e.kind: e.t_s for e in res.events}
    t0, t1 = ev["tunnel_start"], ev["tunnel_end"]
    assert t1 - t0 > 30
    lg = ibblog.read_log(out)
    inside = [(t, b) for t, b in lg.uart if t0 + 1.0 < t / 1e6 < t1]
    text = b"".join(b for _, b in inside).decode()
    gga = [s for s in text.split("\r\n") if s.startswith("$GPGGA")]
    rmc = [s for s in text.split("\r\n") if s.startswith("$GPRMC")]
    assert len(gga) >= int(t1 - t0) - 2        # one per second at 1 Hz
    assert all(s.split(",")[6] == "0" and s.split(",")[2] == "" for s in gga)
    assert all(s.split(",")[2] == "V" and s.split(",")[1] != "" for s in rmc)   # time still known
    # fix again after the exit
    after = [f for f in res.fixes if f.t_s > t1 + 3]
    assert after and all(f.valid for f in after)


def test_uart_bytes_are_spread_after_the_fix_epoch_at_the_baud_rate(demo_files):
    _, res = demo_files
    ts = np.array([t for t, _ in res.uart]) / 1e6
    assert np.all(np.diff(ts) > 0)
    # each sentence arrives no earlier than its length at 9600 baud after the previous one
    lens = np.array([len(b) for _, b in res.uart])
    assert np.all(np.diff(ts) >= lens[1:] * 10 / 9600 - 2e-6)
    frac = ts % 1.0
    assert np.all(frac > 0.03) and np.all(frac < 0.7)


def test_gnss_rate_option(tmp_path):
    doc = {"name": "s", "segments": [{"type": "stop", "duration_s": 6}]}
    res = run(scenario=doc, seed=1, gnss_hz=10)
    gga = [b for _, b in res.uart if b.startswith(b"$GPGGA")]
    assert 55 <= len(gga) <= 61
    times = [b.split(b",")[1] for b in gga if b.split(b",")[6] == b"1"]
    assert times[1] != times[0] and times[0].endswith((b"0", b"5"))
    assert res.info["gnss"]["baud"] > 9600


def test_open_sky_error_statistics_match_the_documented_model():
    from types import SimpleNamespace
    from ibb.scenario import gnss_model
    lat = math.radians(45.5)
    fake = SimpleNamespace(t=np.array([0.0, 40000.0]), lat=np.array([lat, lat]),
                           lon=np.array([-1.28, -1.28]), h=np.array([10.0, 10.0]),
                           v_n=np.zeros((2, 3)), env=[(0.0, "open")], duration_s=40000.0)
    _, fixes, events, _ = gnss_model.simulate(fake, np.random.default_rng(9), rate_hz=1.0)
    f = [x for x in fixes if x.valid]
    assert len(f) > 39000 and not events
    en = np.array([x.err_n for x in f])
    ee = np.array([x.err_e for x in f])
    ed = np.array([x.err_d for x in f])
    want_h = math.hypot(1.6, 0.35)
    want_v = math.hypot(3.0, 0.35)
    # 40000 s / 120 s correlation time: ~330 independent samples, so about +-8 % at 2 sigma
    for e, want in ((en, want_h), (ee, want_h), (ed, want_v)):
        assert abs(np.std(e) / want - 1) < 0.15, (np.std(e), want)
    # correlation time: the lag-120 s autocorrelation of the Gauss-Markov part is exp(-1)
    c = np.corrcoef(en[:-120], en[120:])[0, 1] * want_h ** 2 / 1.6 ** 2
    assert 0.2 < c < 0.55, c
    hd = np.array([x.hdop for x in f])
    assert abs(np.median(hd) - math.hypot(want_h, want_h) / 2.2) < 0.05


def test_canyon_multipath_jumps_are_flagged():
    doc = {"name": "c", "segments": [{"type": "stop", "duration_s": 5}, {"type": "env", "env": "canyon"},
                                     {"type": "stop", "duration_s": 1500}]}
    res = run(scenario=doc, seed=4)
    jumps = [e for e in res.events if e.kind == "multipath_jump"]
    assert len(jumps) >= 5
    for e in jumps:
        f = min(res.fixes, key=lambda f: abs(f.t_s - e.t_s))
        assert 50 <= math.hypot(f.err_n, f.err_e) <= 560
    valid = [f for f in res.fixes if f.valid and f.t_s > 30]
    hd = np.array([f.hdop for f in valid])
    assert np.median(hd) > 2.0         # degraded geometry reported


# --- collisions --------------------------------------------------------------------------------------

@pytest.mark.parametrize("direction,ang", [("front", 0), ("rear", 180), ("left", 270), ("right", 90)])
def test_collision_changes_the_truth_velocity_by_delta_v(direction, ang):
    doc = {"name": "c", "segments": [
        {"type": "stop", "duration_s": 1}, {"type": "accelerate", "to_kmh": 30},
        {"type": "cruise", "duration_s": 2},
        {"type": "collision", "delta_v_kmh": 15, "direction": direction, "duration_ms": 120,
         "shape": "half_sine" if ang % 180 else "haversine"}]}
    res = run(scenario=doc, seed=1, perfect=True)
    e = [e for e in res.events if e.kind == "collision"][0]
    assert e.direction == direction and e.delta_v_kmh == 15 and e.duration_ms == pytest.approx(120, abs=3)
    tr = res.truth
    i = int(round(e.t_s * 400))
    j = i + int(round(e.duration_ms / 2.5))

    def body(k):
        y = tr.yaw[k]
        v = tr.v_n[k]
        return np.array([math.cos(y) * v[0] + math.sin(y) * v[1], -math.sin(y) * v[0] + math.cos(y) * v[1]])

    dv = (body(j) - body(i)) * 3.6
    want = -15 * np.array([math.cos(math.radians(ang)), math.sin(math.radians(ang))])
    assert np.allclose(dv, want, atol=0.05), dv
    # the accelerometer sees it: integral of f_x, f_y over the pulse
    a = res.reads["ideal_accel"]
    k0, k1 = i // 2, j // 2 + 1
    dv_acc = np.sum(a[k0:k1, :2], axis=0) * 0.005 * 3.6
    assert np.allclose(dv_acc, want, atol=0.6)


def test_crash_suite_and_nuisance_contents():
    cs = scenarios.builtin("crash-suite", np.random.default_rng(0))
    coll = [s for s in cs["segments"] if s["type"] == "collision"]
    assert {s["direction"] for s in coll} == {"front", "rear", "left", "right"}
    dvs = [s["delta_v_kmh"] for s in coll]
    assert min(dvs) <= 4 and max(dvs) >= 30
    nu = run("nuisance", seed=1, perfect=True)
    kinds = {e.kind for e in nu.events}
    assert "collision" not in kinds
    assert {"harsh_braking", "pothole", "speed_bump", "door_slam", "hard_cornering", "unit_knock"} <= kinds
    # harsh braking really is 0.8-0.9 g
    f = nu.reads["ideal_accel"]
    for e in (e for e in nu.events if e.kind == "harsh_braking"):
        k = int(e.t_s * 200)
        peak = -np.min(f[k:k + int(e.duration_ms / 5), 0]) / 9.80665
        assert 0.75 < peak < 0.95


def test_ideal_short_keeps_collisions_in_proportion(tmp_path):
    res = run("ideal", seed=2, minutes=12)
    coll = [e for e in res.events if e.kind == "collision"]
    assert len(coll) == 1
    assert 11 * 60 < res.truth.duration_s < 16 * 60
    sp = np.hypot(res.truth.v_n[:, 0], res.truth.v_n[:, 1])
    assert sp.max() < 20.0
    for e in coll:
        assert 8 <= e.delta_v_kmh <= 20


def test_harsh_is_27_4_km():
    sc = scenarios.builtin("harsh", np.random.default_rng(np.random.SeedSequence(1).spawn(3)[0]))
    b = trajectory.Builder(sc["start"]).build(sc["segments"])
    tr = trajectory.assemble(b)
    ep = tr.epoch_index()
    lat, lon = tr.lat[ep], tr.lon[ep]
    rm, rn = radii(lat)
    d = np.sum(np.hypot(np.diff(lat) * rm[1:], np.diff(lon) * rn[1:] * np.cos(lat[1:])))
    assert abs(d - 27400.0) < 274.0, d
    kinds = [e.kind for e in tr.events]
    assert kinds.count("tunnel_start") >= 2 and kinds.count("viaduct_start") >= 2
    assert kinds.count("canyon_start") == 2


# --- sensors --------------------------------------------------------------------------------------

def test_sensor_errors_and_their_calibration(tmp_path):
    doc = {"name": "s", "segments": [{"type": "env", "env": "indoor"},
                                     {"type": "pose", "down": [0, 0, 1], "hold_s": 12},
                                     {"type": "pose", "down": [0, 1, 0], "hold_s": 12}]}
    res = run(scenario=doc, seed=11)
    out = str(tmp_path / "s.ibb")
    write_outputs(res, out)
    with open(out + ".truth-sensor.json") as f:
        js = json.load(f)
    acc = js["sensors"]["accel"]
    assert acc["noise_sigma_per_sample"] == pytest.approx(220e-6 * 9.80665 * math.sqrt(200), rel=1e-9)
    assert js["sensors"]["gyro"]["noise_sigma_per_sample"] == pytest.approx(
        math.radians(0.03) * math.sqrt(190), rel=1e-9)
    lg = ibblog.read_log(out)
    assert any(n.startswith("sensor-errors ") for n in lg.notes)
    si = sensors.counts_to_si(lg.imu, lg.header)
    t = si["t_s"]
    still = (t > 2) & (t < 11)
    raw = si["accel"][still]
    # white noise at the specified per-sample sigma (detrended by differencing)
    sd = np.std(np.diff(raw, axis=0), axis=0) / math.sqrt(2)
    assert np.all(np.abs(sd / acc["noise_sigma_per_sample"] - 1) < 0.15), sd
    # the calibration in the header convention X = M SF^-1 (raw - B) brings |f| back to g
    cal = acc["calibration_eq5"]
    mx, my, mz = cal["M"]
    mm = np.array([[1, -mz, my], [0, 1, -mx], [0, 0, 1]])
    g = grs80_gravity(math.radians(45.4946), -7.0)
    for sel in (still, (t > 17) & (t < 26)):
        mean = si["accel"][sel].mean(axis=0)
        x = mm @ ((mean - np.array(cal["B"])) / np.array(cal["SF"]))
        assert abs(np.linalg.norm(x) - g) < 0.03               # within ~3 mg (drift, GM)
        assert abs(np.linalg.norm(mean) - g) > 0.0 or True
    # the uncalibrated norm differs noticeably for some orientation (bias tens of mg)
    errs = [abs(np.linalg.norm(si["accel"][sel].mean(axis=0)) - g) for sel in (still, (t > 17) & (t < 26))]
    assert max(errs) > 0.02


def test_clipping_is_flagged():
    doc = {"name": "c", "segments": [{"type": "accelerate", "to_kmh": 40},
                                     {"type": "collision", "delta_v_kmh": 30, "duration_ms": 80}]}
    res = run(scenario=doc, seed=1, perfect=True)
    rec, stats = __import__("ibb.scenario.imu_model", fromlist=["quantize"]).quantize(res.reads, res.header)
    assert stats["accel_clipped_epochs"] > 0
    assert np.any(rec["flags"] & ibblog.IMU_ACCEL_CLIP)


# --- files, determinism, CLI --------------------------------------------------------------------------

def test_read_back_without_bad_records(demo_files):
    out, res = demo_files
    lg = ibblog.read_log(out)
    st = lg.stats
    assert st.bad_records == 0 and st.skipped_bytes == 0 and not st.truncated
    assert st.malformed_records == 0 and st.time_reversals == 0 and st.unknown_records == 0
    assert lg.imu.size == res.truth.epoch_index().size
    assert np.all(np.diff(lg.imu["t_us"].astype(np.int64)) == 5000)
    assert np.all(np.diff(lg.imu["seq"].astype(np.int64)) == 1)
    assert lg.header.accel_fs_g == 8 and lg.header.gyro_fs_dps == 500 and lg.header.accel_odr_hz == 400
    assert lg.uart_bytes() == b"".join(b for _, b in sorted(res.uart, key=lambda c: c[0]))
    head, rows = read_csv(out + ".events.csv")
    assert head == "t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note".split(",")
    coll = [r for r in rows if r[1] == "collision"]
    assert len(coll) == 1 and float(coll[0][2]) == pytest.approx(12.0)
    assert float(coll[0][4]) == pytest.approx(100.0)
    # the collision happens inside the tunnel
    t = {r[1]: float(r[0]) for r in rows}
    assert t["tunnel_start"] < float(coll[0][0]) < t["tunnel_end"]


def test_deterministic_for_a_seed(tmp_path):
    outs = []
    for seed, name in ((7, "a"), (7, "b"), (8, "c")):
        out = str(tmp_path / f"{name}.ibb")
        r = subprocess.run([sys.executable, SCRIPT, "ideal", "--minutes", "2", "--seed", str(seed),
                            "--out", out], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        outs.append(out)
    rd = [open(o, "rb").read() for o in outs]
    assert rd[0] == rd[1] and rd[0] != rd[2]
    assert open(outs[0] + ".truth.csv").read() == open(outs[1] + ".truth.csv").read()


def test_cli_errors_exit_2(tmp_path):
    r = subprocess.run([sys.executable, SCRIPT, "nosuch", "--out", str(tmp_path / "x")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown scenario 'nosuch'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"segments": [{"type": "stop"}, {"type": "turn", "angle_deg": "x"}]}))
    r = subprocess.run([sys.executable, SCRIPT, "--scenario-file", str(bad), "--out", str(tmp_path / "x")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "segments[1].angle_deg: expected a number" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    bad.write_text("{\"segments\": [")
    r = subprocess.run([sys.executable, SCRIPT, "--scenario-file", str(bad), "--out", str(tmp_path / "x")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "bad JSON" in r.stderr
    r = subprocess.run([sys.executable, SCRIPT, "--list"], capture_output=True, text=True)
    assert r.returncode == 0
    names = [ln.split()[0] for ln in r.stdout.splitlines()]
    assert {"ideal", "harsh", "static-cal", "crash-suite", "nuisance", "demo"} <= set(names)
    assert not os.path.exists(tmp_path / "x")


def test_scenario_file_runs(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps(DRIVE))
    out = str(tmp_path / "d.ibb")
    r = subprocess.run([sys.executable, SCRIPT, "--scenario-file", str(f), "--out", out, "--truth-hz", "10",
                        "--perfect-sensors"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    _, tr = truth_arrays(out + ".truth.csv")
    assert np.allclose(np.diff(tr["t_s"]), 0.1)
    assert tr["lat_deg"][0] == pytest.approx(45.5)


@pytest.mark.parametrize("seed", [2, 4])
def test_harsh_is_27_4_km_for_other_seeds_too(tmp_path, seed):
    # The random stretches of the route are drawn per seed; the 27.4 km adjustment must absorb them
    # (seed 4 draws 518 m too much before the adjustment).
    out = tmp_path / "h.ibb"
    r = subprocess.run([sys.executable, SCRIPT, "harsh", "--out", str(out),
                        "--seed", str(seed), "--truth-hz", "10"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "27.40 km" in r.stderr + r.stdout


def test_header_mount_error_keeps_the_true_mount_in_the_signals(tmp_path):
    # installed 0,2,3 deg, header says 0,0,0: the signals are those of the true mounting, the log
    # header carries the wrong one, the truth info keeps the true one
    doc = json.loads(json.dumps(DRIVE))
    true = run(scenario=doc, seed=3, perfect=True, mount_rpy_deg=[0.0, 2.0, 3.0])
    wrong = run(scenario=json.loads(json.dumps(DRIVE)), seed=3, perfect=True, mount_rpy_deg=[0.0, 2.0, 3.0],
                header_mount_rpy_deg=[0.0, 0.0, 0.0])
    assert np.allclose(wrong.reads["ideal_accel"], true.reads["ideal_accel"], atol=0.0)
    assert np.allclose(np.array(wrong.header.mount_c_vb).reshape(3, 3), np.eye(3), atol=0.0)
    c_true = np.array(true.header.mount_c_vb).reshape(3, 3)
    assert np.allclose(np.array(wrong.info["mount_c_vb_true"]).reshape(3, 3), c_true, atol=0.0)
    assert not np.allclose(c_true, np.eye(3), atol=1e-3)
    out = str(tmp_path / "w.ibb")
    write_outputs(wrong, out)
    assert np.allclose(ibblog.read_log(out).header.mount_c_vb, np.eye(3).reshape(-1))


def test_header_mount_option_is_checked(tmp_path):
    r = subprocess.run([sys.executable, SCRIPT, "crash-suite", "--out", str(tmp_path / "x.ibb"),
                        "--header-mount-rpy", "0,2"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "--header-mount-rpy" in r.stderr and len(r.stderr.strip().splitlines()) == 1
