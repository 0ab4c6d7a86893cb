"""ibb-import: turn a foreign recording (IMU CSV + optional GNSS CSV) into a native .ibb log.

See `ibb-import --help` and docs/log-format.md, "Importing foreign recordings".
"""
import argparse
import array
import csv
import datetime as dt
import math
import os
import sys
import time

import numpy as np

from . import log, sensors

PROG = "ibb-import"
VERSION = "ibb-import 0.1"
EPOCH_US = 5000                 # 200 Hz epochs
MIN_RATE_HZ = 50.0
# A single interval may exceed 1/50 s by this much (timestamp jitter) before it counts as a gap.
MAX_INTERVAL_S = 1.0 / MIN_RATE_HZ * 1.05
DEFAULT_UTC_START = "2020-01-01T00:00:00Z"
NUM_SV = 10                     # GGA satellites: not in the CSV, a fixed placeholder
HDOP = 1.0                      # GGA HDOP: not in the CSV, a fixed placeholder
KNOTS_PER_MPS = 3600.0 / 1852.0
COURSE_MIN_SPEED_MPS = 0.05     # below this the course field is left empty, as receivers do
NAV_GNSS_LATENCY_S = 0.3        # the firmware's default receiver latency (firmware/nav/nav.c)
MAX_GNSS_DELAY_S = 2.0

IMU_REQUIRED = ("t_s", "ax_mps2", "ay_mps2", "az_mps2", "gx_rads", "gy_rads", "gz_rads")
IMU_GROUPS = (("mx_uT", "my_uT", "mz_uT"),)
GNSS_REQUIRED = ("t_s", "lat_deg", "lon_deg", "h_m")
GNSS_GROUPS = (("vn_mps", "ve_mps", "vd_mps"), ("sigma_h_m", "sigma_v_m"))

HELP_EPILOG = f"""\
IMU CSV: header line t_s,ax_mps2,ay_mps2,az_mps2,gx_rads,gy_rads,gz_rads, optionally
mx_uT,my_uT,mz_uT (columns in any order). Vehicle frame: x forward, y right, z down. ax..az are
specific force as an accelerometer measures it (about -9.81 m/s^2 on z at rest), gx..gz angular
rate in rad/s, mx..mz magnetic field in microtesla. Blank lines and lines starting with '#' are
skipped. t_s must be non-negative and strictly increasing, at {MIN_RATE_HZ:g} Hz or faster (any
interval above {MAX_INTERVAL_S * 1e3:.0f} ms is refused).

The IMU is resampled to 200 Hz epochs at t = t0 + k * 5 ms (t0 = the first sample) by linear
interpolation between the two neighbouring samples, then quantized to the header ranges
(--accel-range, --gyro-range; magnetometer +-1.3 gauss) with the clip flags set. Log time is the
CSV time: t_us = round(t_s * 1e6).

GNSS CSV: t_s,lat_deg,lon_deg,h_m, optionally vn_mps,ve_mps,vd_mps and sigma_h_m,sigma_v_m.
Each fix becomes NMEA sentences in one UART record at the fix time: RMC and GGA, VTG when
velocities are given, GST when sigmas are given (sigma_h_m is taken as the 1-sigma of each of north
and east). GGA altitude is h_m with geoid separation 0 (h_m written as if it were MSL).
vd_mps is not carried by these sentences and is ignored. UTC: --utc-start is the UTC time at
t_s = 0 (default {DEFAULT_UTC_START}). --gnss-delay-s S writes a fix's sentences S seconds after
its t_s (their UTC stays that of t_s), as a receiver sends them after its fix epoch: the firmware
assumes {NAV_GNSS_LATENCY_S:g} s (nav_config_t.gnss_latency_s), so a CSV whose t_s is the time of
validity of each fix replays best with --gnss-delay-s {NAV_GNSS_LATENCY_S:g}. Default 0 (sentences
at t_s); 0 to {MAX_GNSS_DELAY_S:g} s.

Exit status 0 on success, 2 on bad input (no output file is left behind).
"""


class InputError(Exception):
    """A bad input: str() is the one-line message after 'ibb-import: '."""


# ---- CSV ------------------------------------------------------------------------------------------

class Table:
    """Numeric CSV columns plus the physical line number of every row."""

    def __init__(self, name, cols, data, lines):
        self.name, self.cols, self.data, self.lines = name, cols, data, lines

    def __contains__(self, col):
        return col in self.cols

    def __getitem__(self, col):
        return self.data[:, self.cols.index(col)]

    def __len__(self):
        return self.data.shape[0]


def _progress(name, nline, last):
    now = time.monotonic()
    if now - last >= 0.5:
        sys.stderr.write(f"\r{PROG}: {name}: {nline} lines")
        sys.stderr.flush()
        return now
    return last


def read_table(path, required, groups):
    """Read a numeric CSV with a header line. Errors name the file, the line and the column."""
    name = path
    try:
        f = open(path, newline="", encoding="utf-8")
    except OSError as e:
        raise InputError(f"{name}: cannot open: {e.strerror}") from None
    show = sys.stderr.isatty()
    last = time.monotonic()
    with f:
        rd = csv.reader(f)
        cols = None
        rows = array.array("d")   # flat, 8 bytes a value: millions of lines stay small
        lines = array.array("q")
        try:
            for row in rd:
                ln = rd.line_num
                if not row or (len(row) == 1 and not row[0].strip()) or row[0].lstrip().startswith("#"):
                    continue
                if cols is None:
                    cols = [c.strip() for c in row]
                    _check_columns(name, ln, cols, required, groups)
                    ncol = len(cols)
                    continue
                if len(row) != ncol:
                    raise InputError(f"{name}:{ln}: expected {ncol} columns, got {len(row)}")
                try:
                    rows.extend([float(c) for c in row])
                except ValueError:
                    for c, v in zip(cols, row):
                        try:
                            float(v)
                        except ValueError:
                            raise InputError(f"{name}:{ln}: column {c}: not a number {v.strip()!r}") from None
                lines.append(ln)
                if show and (ln & 0xFFFF) == 0:
                    last = _progress(name, ln, last)
        except UnicodeDecodeError:
            raise InputError(f"{name}:{rd.line_num + 1}: not UTF-8 text") from None
        except csv.Error as e:
            raise InputError(f"{name}:{rd.line_num}: {e}") from None
    if show and lines:
        sys.stderr.write(f"\r{PROG}: {name}: {lines[-1]} lines\n")
    if cols is None:
        raise InputError(f"{name}: empty file (no header line)")
    if not rows:
        raise InputError(f"{name}: no data rows")
    data = np.frombuffer(rows, dtype=np.float64).reshape(-1, len(cols))
    lines = np.frombuffer(lines, dtype=np.int64)
    bad = ~np.isfinite(data)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{name}:{lines[r]}: column {cols[c]}: not a finite number '{data[r, c]}'")
    return Table(name, cols, data, lines)


def _check_columns(name, ln, cols, required, groups):
    known = set(required).union(*groups)
    for c in cols:
        if c not in known:
            raise InputError(f"{name}:{ln}: unknown column {c!r} (expected {','.join(required)} "
                             f"and optionally {'; '.join(','.join(g) for g in groups)})")
    for c in set(cols):
        if cols.count(c) > 1:
            raise InputError(f"{name}:{ln}: column {c} appears twice")
    for c in required:
        if c not in cols:
            raise InputError(f"{name}:{ln}: missing column {c}")
    for g in groups:
        have = [c for c in g if c in cols]
        if have and len(have) != len(g):
            missing = [c for c in g if c not in cols]
            raise InputError(f"{name}:{ln}: column {have[0]} needs {','.join(missing)} as well")


def check_time(tab, min_rate=None):
    """t_s non-negative, strictly increasing; with min_rate, no interval above MAX_INTERVAL_S."""
    t = tab["t_s"]
    neg = np.nonzero(t < 0)[0]
    if neg.size:
        i = neg[0]
        raise InputError(f"{tab.name}:{tab.lines[i]}: column t_s: negative time {float(t[i])!r}")
    d = np.diff(t)
    back = np.nonzero(d <= 0)[0]
    if back.size:
        i = back[0] + 1
        raise InputError(f"{tab.name}:{tab.lines[i]}: column t_s: time {float(t[i])!r} does not increase "
                         f"(previous {float(t[i - 1])!r})")
    if min_rate is not None:
        if len(t) < 2:
            raise InputError(f"{tab.name}: needs at least 2 samples")
        gap = np.nonzero(d > MAX_INTERVAL_S)[0]
        if gap.size:
            i = gap[0] + 1
            raise InputError(f"{tab.name}:{tab.lines[i]}: column t_s: {d[i - 1]:.6g} s after the previous "
                             f"sample: rate below {min_rate:g} Hz")


# ---- IMU -----------------------------------------------------------------------------------------

def resample_imu(tab):
    """Epoch times (int64 us) and linearly interpolated columns at t0 + k * 5 ms."""
    t = tab["t_s"]
    t0_us = int(round(t[0] * 1e6))
    last_us = int(round(t[-1] * 1e6))
    n = (last_us - t0_us) // EPOCH_US + 1
    t_us = t0_us + EPOCH_US * np.arange(n, dtype=np.int64)
    te = t_us * 1e-6
    # rounding t0 to the microsecond can put the first/last epoch a hair outside the samples;
    # np.interp holds the end values there, which is what we want
    out = {}
    for c in tab.cols:
        if c != "t_s":
            out[c] = np.interp(te, t, tab[c])
    return t_us, out


def imu_records(t_us, cols, header):
    accel = np.stack([cols["ax_mps2"], cols["ay_mps2"], cols["az_mps2"]], axis=1)
    gyro = np.stack([cols["gx_rads"], cols["gy_rads"], cols["gz_rads"]], axis=1)
    a, ac = sensors.quantize_accel(accel, header.accel_fs_g, hr=header.accel_hr)
    g, gc = sensors.quantize_gyro(gyro, header.gyro_fs_dps)
    flags = np.full(len(t_us), log.IMU_ACCEL_NEW | log.IMU_GYRO_NEW, dtype=np.uint16)
    mag = None
    mc = None
    if "mx_uT" in cols:
        m = np.stack([cols["mx_uT"], cols["my_uT"], cols["mz_uT"]], axis=1)
        mag, mc = sensors.quantize_mag(m, header.mag_gain_code)
        flags |= log.IMU_MAG_NEW
    flags |= log.clip_flags(ac, gc, mc)
    return log.make_imu(t_us, a, g, mag, None, flags, None)


# ---- NMEA ----------------------------------------------------------------------------------------

def nmea_checksum(body):
    """XOR of the characters between '$' and '*', as two upper-case hex digits."""
    c = 0
    for ch in body.encode("ascii"):
        c ^= ch
    return f"{c:02X}"


def nmea(body):
    return f"${body}*{nmea_checksum(body)}\r\n"


def _latlon(value, is_lat):
    """ddmm.mmmmm,N / dddmm.mmmmm,E with the minutes rounded to 1e-5 (carry into degrees)."""
    units = int(round(abs(value) * 60 * 100000))
    deg, rem = divmod(units, 60 * 100000)
    mins = f"{rem // 100000:02d}.{rem % 100000:05d}"
    if is_lat:
        return f"{deg:02d}{mins},{'N' if value >= 0 else 'S'}"
    return f"{deg:03d}{mins},{'E' if value >= 0 else 'W'}"


def _utc_fields(utc):
    """hhmmss.ss and ddmmyy for a datetime, the seconds rounded to 10 ms."""
    cs = int(round(utc.microsecond / 10000.0))
    utc = utc.replace(microsecond=0) + dt.timedelta(milliseconds=10 * cs)
    hms = f"{utc.hour:02d}{utc.minute:02d}{utc.second:02d}.{utc.microsecond // 10000:02d}"
    return hms, f"{utc.day:02d}{utc.month:02d}{utc.year % 100:02d}"


def fix_sentences(utc, lat, lon, h, vel=None, sig=None):
    """The NMEA bytes of one fix: RMC, VTG (with vel), GGA, GST (with sig)."""
    hms, dmy = _utc_fields(utc)
    la, lo = _latlon(lat, True), _latlon(lon, False)
    speed = course = ""
    if vel is not None:
        vn, ve = vel[0], vel[1]
        sp = math.hypot(vn, ve)
        speed = f"{sp * KNOTS_PER_MPS:.3f}"
        if sp >= COURSE_MIN_SPEED_MPS:
            course = f"{math.degrees(math.atan2(ve, vn)) % 360.0:.2f}"
    out = [nmea(f"GPRMC,{hms},A,{la},{lo},{speed},{course},{dmy},,,A")]
    if vel is not None:
        kmh = math.hypot(vel[0], vel[1]) * 3.6
        out.append(nmea(f"GPVTG,{course},T,,M,{speed},N,{kmh:.3f},K,A"))
    out.append(nmea(f"GPGGA,{hms},{la},{lo},1,{NUM_SV:02d},{HDOP:.2f},{h:.1f},M,0.0,M,,"))
    if sig is not None:
        sh, sv = sig
        # u-blox style: range RMS and the error ellipse left empty, the three sigmas filled
        out.append(nmea(f"GPGST,{hms},,,,,{sh:.2f},{sh:.2f},{sv:.2f}"))
    return "".join(out).encode("ascii")


def parse_utc(s):
    txt = s.strip()
    if txt.endswith(("Z", "z")):
        txt = txt[:-1] + "+00:00"
    try:
        t = dt.datetime.fromisoformat(txt)
    except ValueError:
        raise InputError(f"--utc-start: not an ISO 8601 time {s!r} (e.g. {DEFAULT_UTC_START})") from None
    if t.tzinfo is None:
        t = t.replace(tzinfo=dt.timezone.utc)
    return t.astimezone(dt.timezone.utc)


def gnss_uart(tab, utc0, delay_s=0.0):
    """[(t_us, bytes)] for every GNSS fix: the sentences at t_s + delay_s, their UTC that of t_s."""
    lat, lon, h, t = tab["lat_deg"], tab["lon_deg"], tab["h_m"], tab["t_s"]
    for col, v, lim in (("lat_deg", lat, 90.0), ("lon_deg", lon, 180.0)):
        bad = np.nonzero(np.abs(v) > lim)[0]
        if bad.size:
            i = bad[0]
            raise InputError(f"{tab.name}:{tab.lines[i]}: column {col}: {float(v[i])!r} is outside -{lim:g}..{lim:g}")
    has_v = "vn_mps" in tab
    has_s = "sigma_h_m" in tab
    if has_s:
        for col in ("sigma_h_m", "sigma_v_m"):
            bad = np.nonzero(tab[col] < 0)[0]
            if bad.size:
                i = bad[0]
                raise InputError(f"{tab.name}:{tab.lines[i]}: column {col}: negative sigma {float(tab[col][i])!r}")
    out = []
    for i in range(len(tab)):
        utc = utc0 + dt.timedelta(microseconds=int(round(t[i] * 1e6)))
        vel = (tab["vn_mps"][i], tab["ve_mps"][i]) if has_v else None
        sig = (tab["sigma_h_m"][i], tab["sigma_v_m"][i]) if has_s else None
        try:
            b = fix_sentences(utc, lat[i], lon[i], h[i], vel, sig)
        except OverflowError:
            raise InputError(f"{tab.name}:{tab.lines[i]}: column t_s: UTC out of range") from None
        out.append((int(round((t[i] + delay_s) * 1e6)), b))
    return out


# ---- main ------------------------------------------------------------------------------------------

def build_parser():
    p = argparse.ArgumentParser(
        prog=PROG, description="Convert an IMU CSV (and optional GNSS CSV) into a native .ibb log.",
        epilog=HELP_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--imu", required=True, metavar="IMU.csv", help="IMU samples (see below)")
    p.add_argument("--gnss", metavar="GNSS.csv", help="GNSS fixes (see below)")
    p.add_argument("--out", required=True, metavar="LOG", help="the .ibb file to write")
    p.add_argument("--utc-start", default=DEFAULT_UTC_START, metavar="ISO8601",
                   help=f"UTC at t_s = 0 (default {DEFAULT_UTC_START})")
    p.add_argument("--gnss-delay-s", default="0", metavar="S",
                   help=f"write each fix's sentences S s after its t_s (default 0; {NAV_GNSS_LATENCY_S:g} "
                        "matches the firmware's assumed receiver latency)")
    p.add_argument("--accel-range", type=int, default=8, choices=sensors.ACCEL_FS_G, metavar="G",
                   help="accelerometer full scale in g: 2, 4, 8 or 16 (default 8)")
    p.add_argument("--gyro-range", type=int, default=500, choices=sensors.GYRO_FS_DPS, metavar="DPS",
                   help="gyroscope full scale in dps: 250, 500 or 2000 (default 500)")
    return p


def parse_delay(s):
    try:
        v = float(s)
    except ValueError:
        v = math.nan
    if not (0.0 <= v <= MAX_GNSS_DELAY_S):
        raise InputError(f"--gnss-delay-s: expected seconds in 0..{MAX_GNSS_DELAY_S:g}, got {s!r}")
    return v


def run(args):
    utc0 = parse_utc(args.utc_start)
    delay_s = parse_delay(args.gnss_delay_s)
    imu = read_table(args.imu, IMU_REQUIRED, IMU_GROUPS)
    check_time(imu, MIN_RATE_HZ)
    gnss = None
    if args.gnss:
        gnss = read_table(args.gnss, GNSS_REQUIRED, GNSS_GROUPS)
        check_time(gnss)
    has_mag = "mx_uT" in imu
    flags = (log.HDR_MAG_PRESENT if has_mag else 0) | (log.HDR_GNSS_PRESENT if gnss is not None else 0)
    header = log.Header(fw_version="ibb-import 0.1", accel_fs_g=args.accel_range,
                        gyro_fs_dps=args.gyro_range, mag_gain_code=1 if has_mag else 0, flags=flags)
    t_us, cols = resample_imu(imu)
    rec = imu_records(t_us, cols, header)
    uart = gnss_uart(gnss, utc0, delay_s) if gnss is not None else []
    span = imu["t_s"][-1] - imu["t_s"][0]
    rate = (len(imu) - 1) / span
    note = (f"{VERSION}: imu={os.path.basename(args.imu)} ({len(imu)} samples, {rate:.1f} Hz mean), "
            f"resampled to 200 Hz by linear interpolation; "
            + (f"gnss={os.path.basename(args.gnss)} ({len(gnss)} fixes, sentences {delay_s:g} s after t_s); "
               if gnss is not None else "no gnss; ")
            + f"utc at t_s=0: {utc0.strftime('%Y-%m-%dT%H:%M:%S.%fZ')}")
    try:
        with log.LogWriter(args.out, header) as w:
            w.note(note)
            w.write_merged(rec, uart)
    except OSError as e:
        raise InputError(f"{args.out}: cannot write: {e.strerror}") from None
    return len(rec), len(uart)


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        run(args)
    except InputError as e:
        sys.stderr.write(f"{PROG}: {e}\n")
        return 2
    return 0
