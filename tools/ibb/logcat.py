"""Concatenate native logs into one drive with a continuous clock (the soak run's input).

Log k's records are moved in time so that its first IMU epoch comes one epoch period after the
last epoch of log k-1, and its IMU sequence numbers continue log k-1's: a replay sees one long
power-on with no missed epoch. The headers must describe the same device configuration (sensor
ranges, rates, mounting, calibration): a different header would be a different box.

Receiver bytes are edited so the receiver, too, looks continuous (tools/ibb/logmutate.py codecs,
checksums recomputed):
  - UTC: every time (and RMC date) of log k is shifted by the same amount as its clock, corrected for
    a different `utc_start=` in the logs' generator NOTEs, so UTC runs on across the joins;
  - pose (--continue-pose, needs LOG.truth.csv beside each input): log k's drive is rotated about
    the vertical and moved so that it starts where and as log k-1's drive ended (its truth end
    position and heading, as log k-1 was itself moved). The IMU records need no change: a yaw
    rotation of the whole trajectory leaves the body-frame specific force and rate as they are (to
    the Earth rate's and gravity's variation over a few km). Fix positions (RMC, GGA, GLL, GNS) are
    rotated as local east/north offsets from the drive's start (flat Earth: ~2 cm at 10 km) and the
    courses (RMC, VTG) turned by the same angle. Not rotated: the magnetometer counts (the EKF
    does not use them). The sensor errors still change at a join when the logs come from
    different seeds (a different unit's biases); docs/robustness.md states it.

Truth events (LOG.events.csv beside each input, when present) are concatenated with their times
moved the same way into OUT.events.csv. Command line:

    tools/ibb/logcat.py OUT.ibb IN1.ibb IN2.ibb ... [--continue-pose]
"""
from __future__ import annotations

import argparse
import csv
import datetime as _dt
import math
import os
import re
import sys
from pathlib import Path
from typing import List, Optional, Tuple

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from ibb import log as ibblog  # noqa: E402
    from ibb import logmutate  # noqa: E402
else:
    from . import log as ibblog
    from . import logmutate


class CatError(Exception):
    pass


def _utc_start(notes: List[str]) -> Optional[_dt.datetime]:
    for n in notes:
        m = re.search(r"utc_start=(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(?:\.\d+)?)Z", n)
        if m:
            return _dt.datetime.fromisoformat(m.group(1))
    return None


EARTH_R_M = logmutate.EARTH_R_M


class Pose:
    """p -> anchor + R(rot) (p - start), on local east/north offsets; headings + rot."""

    def __init__(self, start=(0.0, 0.0), anchor=(0.0, 0.0), rot_deg=0.0):
        self.start, self.anchor, self.rot = start, anchor, rot_deg
        self.c, self.s = math.cos(math.radians(rot_deg)), math.sin(math.radians(rot_deg))

    def identity(self):
        return self.rot == 0.0 and self.start == self.anchor

    def apply(self, lat, lon):
        k = math.cos(math.radians(self.start[0]))
        e = math.radians(lon - self.start[1]) * EARTH_R_M * k
        n = math.radians(lat - self.start[0]) * EARTH_R_M
        # a heading (clockwise from north) increased by rot: rotate (e, n) clockwise
        e2 = e * self.c + n * self.s
        n2 = -e * self.s + n * self.c
        ka = math.cos(math.radians(self.anchor[0]))
        return (self.anchor[0] + math.degrees(n2 / EARTH_R_M), self.anchor[1] + math.degrees(e2 / (EARTH_R_M * ka)))

    def course(self, deg):
        return (deg + self.rot) % 360.0


def _truth_ends(path):
    """(lat, lon, yaw_deg) of the first and the last row of LOG.truth.csv."""
    with open(path, "rb") as f:
        head = f.readline().decode().strip().split(",")
        first = f.readline().decode().strip().split(",")
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - 4096))
        last = f.read().decode().strip().splitlines()[-1].split(",")
    try:
        ix = [head.index(c) for c in ("lat_deg", "lon_deg", "yaw_deg")]
        return tuple(float(first[i]) for i in ix), tuple(float(last[i]) for i in ix)
    except (ValueError, IndexError):
        raise CatError(f"{path}: not a truth CSV (needs lat_deg, lon_deg, yaw_deg)") from None


def _fixes(uart) -> Tuple[Optional[Tuple[float, float]], Optional[Tuple[float, float]]]:  # used by tests
    """First and last (lat, lon) of a valid-checksum RMC/GGA with a position."""
    first = last = None
    for _, data in uart:
        for m in logmutate._SENTENCE.finditer(data):
            body = data[m.start() + 1:m.start(3) - 1]
            if logmutate.checksum(body) != int(m.group(3), 16):
                continue
            addr = m.group(1).decode("ascii")
            typ = addr[-3:]
            if typ not in ("RMC", "GGA"):
                continue
            f = m.group(2).decode("ascii", errors="replace").split(",")
            i = logmutate.POS_FIELDS[typ]
            if len(f) < i + 4 or (typ == "RMC" and f[1] != "A") or (typ == "GGA" and f[5:6] in (["0"], [""])):
                continue
            lat = logmutate.parse_latlon(f[i], f[i + 1], 2)
            lon = logmutate.parse_latlon(f[i + 2], f[i + 3], 3)
            if lat is None or lon is None:
                continue
            if first is None:
                first = (lat, lon)
            last = (lat, lon)
    return first, last


def _edit(data: bytes, shift_s: float, pose: Pose) -> bytes:
    out, pos = [], 0
    for m in logmutate._SENTENCE.finditer(data):
        body = data[m.start() + 1:m.start(3) - 1]
        if logmutate.checksum(body) != int(m.group(3), 16):
            continue
        addr = m.group(1).decode("ascii")
        typ = addr[-3:]
        f = m.group(2).decode("ascii", errors="replace").split(",")
        g = list(f)
        if shift_s and typ in logmutate.TIME_FIELDS:
            i = logmutate.TIME_FIELDS[typ]
            if len(g) > i and len(g[i]) >= 6:
                date = g[8] if typ == "RMC" and len(g) > 8 else None
                g[i], nd = logmutate.shift_time(g[i], date, shift_s)
                if date is not None:
                    g[8] = nd
        if not pose.identity() and typ in logmutate.POS_FIELDS:
            i = logmutate.POS_FIELDS[typ]
            if len(g) >= i + 4:
                lat = logmutate.parse_latlon(g[i], g[i + 1], 2)
                lon = logmutate.parse_latlon(g[i + 2], g[i + 3], 3)
                if lat is not None and lon is not None:
                    lat, lon = pose.apply(lat, lon)
                    g[i], g[i + 1] = logmutate.format_latlon(lat, 2, logmutate._decimals(g[i]))
                    g[i + 2], g[i + 3] = logmutate.format_latlon(lon, 3, logmutate._decimals(g[i + 2]))
        if pose.rot:
            for j in ((7,) if typ == "RMC" else (0, 2) if typ == "VTG" else ()):
                if len(g) > j and g[j]:
                    try:
                        g[j] = f"{pose.course(float(g[j])):.{logmutate._decimals(g[j])}f}"
                    except ValueError:
                        pass
        if g != f:
            out.append(data[pos:m.start()])
            out.append(logmutate.sentence(addr, g))
            pos = m.end()
    if pos == 0:
        return data
    out.append(data[pos:])
    return b"".join(out)


def _same_device(a: ibblog.Header, b: ibblog.Header) -> Optional[str]:
    for f in ("epoch_hz", "accel_fs_g", "accel_flags", "accel_odr_hz", "gyro_fs_dps", "gyro_odr_hz",
              "mag_gain_code", "flags", "mag_odr_dhz", "mount_c_vb", "cal_id", "cal_accel", "cal_gyro", "cal_mag"):
        if getattr(a, f) != getattr(b, f):
            return f
    return None


def concat(out, inputs, continue_pose=False) -> dict:
    """Write the concatenation; returns figures: logs, epochs, duration_s, offsets_s, collisions."""
    if not inputs:
        raise CatError("no input logs")
    first_hdr = None
    t_next = 0           # t_us the next log's first epoch must land on
    seq_next = 0
    utc0 = None
    end_out = None       # (lat, lon, yaw) where the previous drive ended, output coordinates
    period = None
    offsets, events = [], []
    epochs = 0
    ev_fields = None
    w = None
    try:
        for k, path in enumerate(inputs):
            try:
                lg = ibblog.read_log(path)
            except ibblog.LogError as e:
                raise CatError(str(e)) from None
            except OSError as e:
                raise CatError(f"{path}: cannot open ({e.strerror})") from None
            if lg.imu.shape[0] == 0:
                raise CatError(f"{path}: no IMU record")
            if first_hdr is None:
                first_hdr = lg.header
                period = 1_000_000 // first_hdr.epoch_hz
                utc0 = _utc_start(lg.notes)
                w = ibblog.LogWriter(out, first_hdr)
                w.note(f"logcat {len(inputs)} logs" + (" continue-pose" if continue_pose else ""))
                for n in lg.notes:
                    w.note(n)
            else:
                bad = _same_device(first_hdr, lg.header)
                if bad:
                    raise CatError(f"{path}: header {bad} differs from {inputs[0]}'s (not the same device)")
            t0 = int(lg.imu["t_us"][0])
            shift_us = (t_next - t0) if k else 0
            t_floor = t_next - period if k else 0   # the previous log's last epoch
            shift_s = shift_us / 1e6
            u = _utc_start(lg.notes)
            utc_shift = shift_s - ((u - utc0).total_seconds() if (u and utc0) else 0.0)
            pose = Pose()
            if continue_pose:
                tp = Path(f"{path}.truth.csv")
                if not tp.exists():
                    raise CatError(f"{tp}: missing (--continue-pose needs each log's truth)")
                (la0, lo0, y0), (la1, lo1, y1) = _truth_ends(tp)
                if end_out is not None:
                    pose = Pose((la0, lo0), end_out[:2], (end_out[2] - y0 + 180.0) % 360.0 - 180.0)
                else:
                    pose = Pose((la0, lo0), (la0, lo0), 0.0)
                end_out = pose.apply(la1, lo1) + (y1 + pose.rot,)
            imu = lg.imu.copy()
            imu["t_us"] = imu["t_us"].astype("u8") + shift_us
            imu["seq"] = (seq_next + (imu["seq"].astype("i8") - int(imu["seq"][0]))) & 0xFFFFFFFF
            uart = [(max(t_floor, t + shift_us), _edit(b, utc_shift if k else 0.0, pose)) for t, b in lg.uart]
            if k:
                w.note(f"logcat: {os.path.basename(str(path))} from t={(t0 + shift_us) / 1e6:.3f} s")
            w.write_merged(imu, uart)
            offsets.append(shift_s)
            epochs += imu.shape[0]
            t_next = int(imu["t_us"][-1]) + period
            seq_next = (int(imu["seq"][-1]) + 1) & 0xFFFFFFFF
            evp = Path(f"{path}.events.csv")
            if evp.exists():
                with open(evp, newline="") as f:
                    rd = csv.DictReader(f)
                    ev_fields = ev_fields or rd.fieldnames
                    for row in rd:
                        row["t_s"] = f"{float(row['t_s']) + shift_s:.4f}"
                        if not pose.identity() and row.get("lat_deg") and row.get("lon_deg"):
                            la, lo = pose.apply(float(row["lat_deg"]), float(row["lon_deg"]))
                            row["lat_deg"], row["lon_deg"] = f"{la:.9f}", f"{lo:.9f}"
                        events.append(row)
        w.close()
    except BaseException:
        if w is not None:
            w.abort()
        raise
    if ev_fields:
        tmp = f"{out}.events.csv.part"
        with open(tmp, "w", newline="") as f:
            wr = csv.DictWriter(f, fieldnames=ev_fields)
            wr.writeheader()
            wr.writerows(events)
        os.replace(tmp, f"{out}.events.csv")
    return {"logs": len(inputs), "epochs": epochs, "duration_s": t_next / 1e6, "offsets_s": offsets,
            "collisions": sum(1 for e in events if e.get("kind") == "collision")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="logcat", description="Concatenate native logs with a continuous clock.")
    ap.add_argument("out")
    ap.add_argument("inputs", nargs="+")
    ap.add_argument("--continue-pose", action="store_true",
                    help="rotate and move each drive to start where and as the previous one ended (needs LOG.truth.csv)")
    a = ap.parse_args(argv)
    try:
        if any(Path(a.out).resolve() == Path(p).resolve() for p in a.inputs):
            raise CatError("output would overwrite an input")
        fig = concat(a.out, a.inputs, a.continue_pose)
    except (CatError, ValueError, OSError) as e:
        print(f"logcat: {e}", file=sys.stderr)
        return 2
    print(f"logcat: {fig['logs']} logs, {fig['epochs']} epochs, {fig['duration_s']:.1f} s -> {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
