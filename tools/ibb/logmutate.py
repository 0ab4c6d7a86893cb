"""Receiver faults written into a native log: NMEA sentences in the UART records are edited and
re-checksummed, everything else (IMU records, UBX bytes, damaged sentences) is copied unchanged.

This is how the fault campaign (tools/ibb-faults) gives the firmware a receiver that reports a
valid-looking fix that is wrong, which the byte-level faults of `ibb-sim replay --fault` cannot:

    multipath=T0:T1:DIST_M:BEARING_DEG   position sentences (RMC, GGA, GLL, GNS) in T0 <= t < T1 are
                                         moved DIST_M metres toward BEARING_DEG (a multipath jump)
    absurd=T0:T1:KIND                    KIND far: the fix is reported at 89.99 N 179.99 E
                                         (thousands of km away); null: at 0 N 0 E; alt: GGA altitude
                                         99999.9 m; speed: RMC speed 9999 knots, VTG 18518 km/h
    time-jump=T0:SECONDS                 from T0 on, every UTC time (and the RMC date) is shifted
                                         by SECONDS (negative goes back; carries into the date)

Times are log times in seconds (a UART record's t_us / 1e6). The offset uses a spherical Earth
(R = 6 378 137 m): the distance is right to a few 0.1 % for the 50-500 m of a multipath jump.
The output is written with ibb.log.LogWriter (to OUT.part, renamed when complete); a NOTE
record names the mutations. Command line:

    tools/ibb/logmutate.py IN.ibb OUT.ibb --op multipath=70:76:150:90 [--op ...]
"""
from __future__ import annotations

import argparse
import datetime as _dt
import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Tuple

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from ibb import log as ibblog  # noqa: E402
else:
    from . import log as ibblog

EARTH_R_M = 6378137.0
_SENTENCE = re.compile(rb"\$([A-Z0-9]{2,6}),([^\r\n$*]*)\*([0-9A-Fa-f]{2})\r\n")

# sentence type -> index (in the field list after the address) of lat, N/S, lon, E/W
POS_FIELDS = {"RMC": 2, "GGA": 1, "GLL": 0, "GNS": 1}
# sentence type -> index of the hhmmss.ss time field
TIME_FIELDS = {"RMC": 0, "GGA": 0, "GST": 0, "GLL": 4, "GNS": 0, "ZDA": 0}


class MutateError(Exception):
    pass


def checksum(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def sentence(address: str, fields: List[str]) -> bytes:
    body = ",".join([address] + fields).encode("ascii")
    return b"$" + body + b"*%02X\r\n" % checksum(body)


@dataclass
class Op:
    kind: str            # multipath, absurd, time-jump
    t0: float
    t1: float            # inf for time-jump
    dist_m: float = 0.0
    bearing_deg: float = 0.0
    what: str = ""       # absurd kind
    seconds: float = 0.0

    def active(self, t_s: float) -> bool:
        return self.t0 <= t_s < self.t1

    def describe(self) -> str:
        if self.kind == "multipath":
            return f"multipath={self.t0:g}:{self.t1:g}:{self.dist_m:g}:{self.bearing_deg:g}"
        if self.kind == "absurd":
            return f"absurd={self.t0:g}:{self.t1:g}:{self.what}"
        return f"time-jump={self.t0:g}:{self.seconds:g}"


def parse_op(spec: str) -> Op:
    name, _, val = spec.partition("=")
    parts = val.split(":") if val else []

    def num(s, what):
        try:
            v = float(s)
        except ValueError:
            raise MutateError(f"{spec}: {what} is not a number: '{s}'") from None
        if not math.isfinite(v):
            raise MutateError(f"{spec}: {what} must be finite")
        return v

    if name == "multipath":
        if len(parts) != 4:
            raise MutateError(f"{spec}: multipath needs T0:T1:DIST_M:BEARING_DEG")
        op = Op("multipath", num(parts[0], "T0"), num(parts[1], "T1"), dist_m=num(parts[2], "DIST_M"),
                bearing_deg=num(parts[3], "BEARING_DEG"))
    elif name == "absurd":
        if len(parts) != 3 or parts[2] not in ("far", "null", "alt", "speed"):
            raise MutateError(f"{spec}: absurd needs T0:T1:KIND with KIND far, null, alt or speed")
        op = Op("absurd", num(parts[0], "T0"), num(parts[1], "T1"), what=parts[2])
    elif name == "time-jump":
        if len(parts) != 2:
            raise MutateError(f"{spec}: time-jump needs T0:SECONDS")
        op = Op("time-jump", num(parts[0], "T0"), math.inf, seconds=num(parts[1], "SECONDS"))
    else:
        raise MutateError(f"unknown mutation '{name}' (have multipath, absurd, time-jump)")
    if op.t1 <= op.t0:
        raise MutateError(f"{spec}: needs T1 > T0")
    return op


# ---- field codecs ----------------------------------------------------------------------------

def _decimals(s: str) -> int:
    return len(s.split(".", 1)[1]) if "." in s else 0


def parse_latlon(val: str, hemi: str, deg_digits: int) -> Optional[float]:
    if not val or len(val) < deg_digits + 2:
        return None
    try:
        d = int(val[:deg_digits]) + float(val[deg_digits:]) / 60.0
    except ValueError:
        return None
    return -d if hemi in ("S", "W") else d


def format_latlon(deg: float, deg_digits: int, decimals: int) -> Tuple[str, str]:
    pos = "N" if deg_digits == 2 else "E"
    neg = "S" if deg_digits == 2 else "W"
    hemi = pos if deg >= 0 else neg
    a = abs(deg)
    whole = int(a)
    minutes = round((a - whole) * 60.0, decimals)
    if minutes >= 60.0:
        whole, minutes = whole + 1, 0.0
    width = 3 + decimals if decimals else 2
    return f"{whole:0{deg_digits}d}{minutes:0{width}.{decimals}f}", hemi


def offset_deg(lat: float, lon: float, dist_m: float, bearing_deg: float) -> Tuple[float, float]:
    b = math.radians(bearing_deg)
    dlat = dist_m * math.cos(b) / EARTH_R_M
    dlon = dist_m * math.sin(b) / (EARTH_R_M * math.cos(math.radians(lat)))
    return lat + math.degrees(dlat), lon + math.degrees(dlon)


def shift_time(hms: str, ddmmyy: Optional[str], seconds: float) -> Tuple[str, Optional[str]]:
    """hhmmss.ss (+ optional ddmmyy) shifted by seconds; the decimals of hms are kept."""
    dec = _decimals(hms)
    try:
        h, m, s = int(hms[0:2]), int(hms[2:4]), float(hms[4:])
    except ValueError:
        return hms, ddmmyy
    if ddmmyy and len(ddmmyy) == 6 and ddmmyy.isdigit():
        base = _dt.datetime(2000 + int(ddmmyy[4:6]), int(ddmmyy[2:4]), int(ddmmyy[0:2]))
    else:
        base = _dt.datetime(2000, 1, 1)
    t = base + _dt.timedelta(hours=h, minutes=m, seconds=s + seconds)
    frac = t.second + t.microsecond / 1e6
    width = 3 + dec if dec else 2
    out = f"{t.hour:02d}{t.minute:02d}{frac:0{width}.{dec}f}"
    if out[4:6] == "60":   # rounding up to a whole minute: format again from the rounded time
        t = t.replace(microsecond=0) + _dt.timedelta(seconds=1)
        out = f"{t.hour:02d}{t.minute:02d}{t.second:0{width}.{dec}f}"
    date = f"{t.day:02d}{t.month:02d}{t.year % 100:02d}" if ddmmyy else ddmmyy
    return out, date


# ---- sentences -------------------------------------------------------------------------------

def mutate_sentence(address: str, fields: List[str], ops: List[Op], t_s: float) -> List[str]:
    typ = address[2:] if len(address) == 5 else address[-3:]
    fields = list(fields)
    for op in ops:
        if not op.active(t_s):
            continue
        if op.kind in ("multipath", "absurd") and typ in POS_FIELDS and op.what not in ("alt", "speed"):
            i = POS_FIELDS[typ]
            if len(fields) < i + 4:
                continue
            lat = parse_latlon(fields[i], fields[i + 1], 2)
            lon = parse_latlon(fields[i + 2], fields[i + 3], 3)
            if lat is None or lon is None:
                continue  # no fix in this sentence: nothing to move
            if op.kind == "multipath":
                lat, lon = offset_deg(lat, lon, op.dist_m, op.bearing_deg)
            elif op.what == "far":
                lat, lon = 89.99, 179.99
            else:
                lat, lon = 0.0, 0.0
            fields[i], fields[i + 1] = format_latlon(lat, 2, _decimals(fields[i]))
            fields[i + 2], fields[i + 3] = format_latlon(lon, 3, _decimals(fields[i + 2]))
        elif op.kind == "absurd" and op.what == "alt" and typ == "GGA" and len(fields) > 8 and fields[8]:
            fields[8] = "99999.9"
        elif op.kind == "absurd" and op.what == "speed":
            if typ == "RMC" and len(fields) > 6 and fields[6]:
                fields[6] = "9999.000"
            elif typ == "VTG" and len(fields) > 6:
                if fields[4]:
                    fields[4] = "9999.000"
                if fields[6]:
                    fields[6] = "18518.000"
        elif op.kind == "time-jump" and typ in TIME_FIELDS:
            i = TIME_FIELDS[typ]
            if len(fields) <= i or len(fields[i]) < 6:
                continue
            date = fields[8] if typ == "RMC" and len(fields) > 8 else None
            fields[i], new_date = shift_time(fields[i], date, op.seconds)
            if date is not None:
                fields[8] = new_date
    return fields


def mutate_bytes(data: bytes, ops: List[Op], t_s: float, counts: dict) -> bytes:
    """Every checksummed sentence in data is rewritten; bytes between sentences are kept."""
    out = []
    pos = 0
    for m in _SENTENCE.finditer(data):
        body = data[m.start() + 1:m.start(3) - 1]
        if checksum(body) != int(m.group(3), 16):
            continue  # damaged on the wire: leave it damaged
        address = m.group(1).decode("ascii")
        fields = m.group(2).decode("ascii", errors="replace").split(",")
        new = mutate_sentence(address, fields, ops, t_s)
        if new != fields:
            counts["sentences"] = counts.get("sentences", 0) + 1
            out.append(data[pos:m.start()])
            out.append(sentence(address, new))
            pos = m.end()
    if pos == 0:
        return data
    out.append(data[pos:])
    return b"".join(out)


def mutate_log(src, dst, ops: List[Op]) -> dict:
    """Copy src to dst with ops applied; returns {'sentences': n changed, 'uart_records': n}."""
    try:
        lg = ibblog.read_log(src)
    except ibblog.LogError as e:
        raise MutateError(str(e)) from None
    counts = {"sentences": 0, "uart_records": len(lg.uart)}
    uart = [(t, mutate_bytes(b, ops, t / 1e6, counts)) for t, b in lg.uart]
    with ibblog.LogWriter(dst, lg.header) as w:
        for n in lg.notes:
            w.note(n)
        w.note("logmutate " + " ".join(op.describe() for op in ops))
        w.write_merged(lg.imu, uart)
    return counts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="logmutate", description=__doc__.split("\n\n")[0])
    ap.add_argument("src", help="input native log")
    ap.add_argument("dst", help="output native log")
    ap.add_argument("--op", action="append", default=[], metavar="SPEC",
                    help="multipath=T0:T1:DIST_M:BEARING_DEG, absurd=T0:T1:far|null|alt|speed, time-jump=T0:SECONDS")
    a = ap.parse_args(argv)
    try:
        if not a.op:
            raise MutateError("no --op given")
        ops = [parse_op(s) for s in a.op]
        if not os.path.isfile(a.src):
            raise MutateError(f"{a.src}: cannot open (no such file)")
        if Path(a.src).resolve() == Path(a.dst).resolve():
            raise MutateError("output would overwrite the input")
        counts = mutate_log(a.src, a.dst, ops)
    except (MutateError, OSError, ValueError) as e:
        print(f"logmutate: {e}", file=sys.stderr)
        return 2
    print(f"logmutate: {counts['sentences']} sentences changed -> {a.dst}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
