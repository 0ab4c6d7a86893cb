"""u-blox 7 style GNSS receiver: fixes from the truth plus an error model, NMEA 0183 output on a UART.

Per fix epoch (t = n / rate, UTC = utc_start + t) the receiver outputs, in u-blox order,
RMC, VTG, GGA, GSA, GST with the GP talker (GPS only, the u-blox 7 default), 2-decimal UTC
(hhmmss.ss), ddmm.mmmmm / dddmm.mmmmm positions, MSL altitude with the geoid separation field.

Position error per NED axis: sigma(env) * x(t) + white, x a unit first-order Gauss-Markov
process whose correlation time depends on the environment; sigma changes smoothly (3 s) between
environments. Environments:

  open     sigma_h 1.6 m/axis, sigma_v 3 m, tau 120 s, white 0.35 m, 9-12 satellites
  viaduct  sigma_h 4 m, sigma_v 8 m, tau 15 s, white 1.2 m, 5-7 satellites (brief degradation)
  canyon   sigma_h 7 m, sigma_v 12 m, tau 25 s, white 2 m, 4-7 satellites, multipath jumps of
           50-500 m (log-uniform) lasting 2-8 s at about one per 120 s (events CSV kind
           multipath_jump)
  tunnel   no fix; the receiver keeps talking (GGA quality 0, empty position, RMC status V);
           fix again 2 s after the exit (re-acquisition)
  indoor   no fix (and, if there never was one, no time either: empty time fields)

HDOP = horizontal RMS error / UERE(env) (UERE 2.2 m open, 3.0 viaduct, 4.0 canyon), VDOP likewise,
GST reports the model sigmas (it does not know about a multipath jump, as a real receiver would
not). Time to first fix: `ttff_s` (hot start, default 3 s); no time before the first fix.

Bytes leave at `baud` (10 bits per byte) starting 30-60 ms after the fix epoch; each sentence is one
UART chunk stamped with the time its last byte arrived.
"""
import dataclasses
import datetime as dt
import math

import numpy as np

from . import earth
from .trajectory import Event

ENV = {
    "open": dict(fix=True, sig_h=1.6, sig_v=3.0, tau=120.0, white=0.35, vel=0.05, nsat=(9, 12),
                 uere=2.2, jump_rate=0.0),
    "viaduct": dict(fix=True, sig_h=4.0, sig_v=8.0, tau=15.0, white=1.2, vel=0.25, nsat=(5, 7),
                    uere=3.0, jump_rate=0.0),
    "canyon": dict(fix=True, sig_h=7.0, sig_v=12.0, tau=25.0, white=2.0, vel=0.35, nsat=(4, 7),
                   uere=4.0, jump_rate=1.0 / 120.0),
    "tunnel": dict(fix=False, sig_h=7.0, sig_v=12.0, tau=25.0, white=2.0, vel=0.3, nsat=(0, 0),
                   uere=4.0, jump_rate=0.0),
    "indoor": dict(fix=False, sig_h=7.0, sig_v=12.0, tau=25.0, white=2.0, vel=0.3, nsat=(0, 0),
                   uere=4.0, jump_rate=0.0),
}
ENV_NAMES = tuple(ENV)
REACQ_S = 2.0
PRN_POOL = (2, 5, 6, 7, 9, 12, 13, 15, 17, 19, 20, 24, 25, 29, 30)
BAUDS = (9600, 19200, 38400, 57600, 115200)
MPS_TO_KNOTS = 3600.0 / 1852.0

DEFAULT_UTC_START = "2024-05-14T09:00:00Z"


def parse_utc(s):
    """ISO-8601 UTC (Z or +00:00) -> aware datetime; ValueError with a one-line message."""
    try:
        d = dt.datetime.fromisoformat(s.replace("Z", "+00:00"))
    except (ValueError, AttributeError):
        raise ValueError(f"bad UTC time {s!r} (expected e.g. {DEFAULT_UTC_START})") from None
    if d.tzinfo is None:
        d = d.replace(tzinfo=dt.timezone.utc)
    return d.astimezone(dt.timezone.utc)


def checksum(body: str) -> str:
    c = 0
    for ch in body.encode("ascii"):
        c ^= ch
    return f"{c:02X}"


def sentence(body: str) -> bytes:
    return f"${body}*{checksum(body)}\r\n".encode("ascii")


def fmt_lat(lat_deg):
    units = int(round(abs(lat_deg) * 60.0 * 1e5))      # 1e-5 minute
    d, m = divmod(units, 60 * 100000)
    return f"{d:02d}{m // 100000:02d}.{m % 100000:05d}", ("N" if lat_deg >= 0 else "S")


def fmt_lon(lon_deg):
    units = int(round(abs(lon_deg) * 60.0 * 1e5))
    d, m = divmod(units, 60 * 100000)
    return f"{d:03d}{m // 100000:02d}.{m % 100000:05d}", ("E" if lon_deg >= 0 else "W")


def fmt_time(t: dt.datetime):
    cs = int(round(t.microsecond / 1e4))
    if cs == 100:  # never print .100
        t = t.replace(microsecond=0) + dt.timedelta(seconds=1)
        cs = 0
    return f"{t.hour:02d}{t.minute:02d}{t.second:02d}.{cs:02d}"


def fmt_date(t: dt.datetime):
    return f"{t.day:02d}{t.month:02d}{t.year % 100:02d}"


@dataclasses.dataclass
class Fix:
    t_s: float
    utc: dt.datetime
    time_known: bool
    valid: bool
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    h_m: float = 0.0
    vn: float = 0.0
    ve: float = 0.0
    vd: float = 0.0
    nsat: int = 0
    hdop: float = 99.99
    vdop: float = 99.99
    pdop: float = 99.99
    sig_n: float = 0.0
    sig_e: float = 0.0
    sig_d: float = 0.0
    rms: float = 0.0
    err_n: float = 0.0
    err_e: float = 0.0
    err_d: float = 0.0


def nmea_for_fix(f: Fix):
    tm = fmt_time(f.utc) if f.time_known else ""
    dd = fmt_date(f.utc) if f.time_known else ""
    if not f.valid:
        return [
            sentence(f"GPRMC,{tm},V,,,,,,,{dd},,,N"),
            sentence("GPVTG,,,,,,,,,N"),
            sentence(f"GPGGA,{tm},,,,,0,00,99.99,,,,,,"),
            sentence("GPGSA,A,1,,,,,,,,,,,,,99.99,99.99,99.99"),
            sentence(f"GPGST,{tm},,,,,,,"),
        ]
    la, ns = fmt_lat(f.lat_deg)
    lo, ew = fmt_lon(f.lon_deg)
    sp = math.hypot(f.vn, f.ve)
    kn = sp * MPS_TO_KNOTS
    cog = ""
    if sp >= 0.1:
        cog = f"{math.degrees(math.atan2(f.ve, f.vn)) % 360.0:.2f}"
        if cog == "360.00":
            cog = "0.00"
    sep = float(earth.geoid_separation_m(f.lat_deg, f.lon_deg))
    msl = f.h_m - sep
    prns = [f"{p:02d}" for p in PRN_POOL[:f.nsat]][:12]
    prns += [""] * (12 - len(prns))
    return [
        sentence(f"GPRMC,{tm},A,{la},{ns},{lo},{ew},{kn:.3f},{cog},{dd},,,A"),
        sentence(f"GPVTG,{cog},T,,M,{kn:.3f},N,{sp * 3.6:.3f},K,A"),
        sentence(f"GPGGA,{tm},{la},{ns},{lo},{ew},1,{f.nsat:02d},{f.hdop:.2f},{msl:.1f},M,"
                 f"{sep:.1f},M,,"),
        sentence(f"GPGSA,A,3,{','.join(prns)},{f.pdop:.2f},{f.hdop:.2f},{f.vdop:.2f}"),
        sentence(f"GPGST,{tm},{f.rms:.1f},,,,{f.sig_n:.1f},{f.sig_e:.1f},{f.sig_d:.1f}"),
    ]


BOOT_TXT = ("GPTXT,01,01,02,u-blox ag - www.u-blox.com", "GPTXT,01,01,02,HW  UBX-G70xx   00070000 ")


def env_at(env_list, t):
    """Environment name at time t from [(t_start, name), ...] (sorted)."""
    starts = np.array([e[0] for e in env_list])
    i = np.searchsorted(starts, t, side="right") - 1
    return [env_list[max(0, k)][1] for k in np.atleast_1d(i)]


def choose_baud(rate_hz, baud=None):
    """Smallest standard baud rate at which a full set of sentences fits in 80 % of the period."""
    need = 320 * 10 * rate_hz / 0.8  # RMC+VTG+GGA+GSA+GST are at most ~310 bytes per fix
    if baud is not None:
        return baud
    for b in BAUDS:
        if b >= need:
            return b
    return BAUDS[-1]


def simulate(truth, rng, rate_hz=1.0, utc_start=DEFAULT_UTC_START, baud=None, ttff_s=3.0):
    """Returns (uart chunks [(t_us, bytes)], fixes [Fix], events [Event], info dict)."""
    t0_utc = parse_utc(utc_start)
    baud = choose_baud(rate_hz, baud)
    byte_s = 10.0 / baud
    t_end = truth.duration_s
    nfix = int(math.floor(t_end * rate_hz + 1e-9)) + 1
    tf = np.arange(nfix) / rate_hz
    envs = env_at(truth.env, tf)
    # reacquisition: no fix until REACQ_S after leaving a no-fix environment
    last_nofix_end = -1e9
    lat = np.interp(tf, truth.t, truth.lat)
    lon = np.interp(tf, truth.t, truth.lon)
    h = np.interp(tf, truth.t, truth.h)
    v = np.stack([np.interp(tf, truth.t, truth.v_n[:, k]) for k in range(3)], axis=-1)
    rm, rn = earth.radii(lat)

    x = rng.standard_normal(3)        # unit Gauss-Markov state (N, E, D)
    sig = None
    dtf = 1.0 / rate_hz
    a_s = math.exp(-dtf / 3.0)
    jump = None                       # (end_t, dn, de)
    chunks = []
    fixes = []
    events = []
    had_fix = False
    nsat_cur = None
    t_boot = 0.05
    for line in BOOT_TXT:
        t_boot += len(sentence(line)) * byte_s
        chunks.append((int(round(t_boot * 1e6)), sentence(line)))
    tx_free = t_boot
    prev_env = envs[0]
    for i in range(nfix):
        t = float(tf[i])
        e = ENV[envs[i]]
        if not e["fix"]:
            last_nofix_end = t
        target = np.array([e["sig_h"], e["sig_h"], e["sig_v"]])
        sig = target if sig is None else a_s * sig + (1 - a_s) * target
        phi = math.exp(-dtf / e["tau"])
        x = phi * x + math.sqrt(1 - phi * phi) * rng.standard_normal(3)
        white = rng.standard_normal(3) * e["white"]
        err = sig * x + white
        valid = e["fix"] and t >= ttff_s and (t - last_nofix_end) >= REACQ_S
        if envs[i] != prev_env:
            nsat_cur = None
            prev_env = envs[i]
        # multipath jump (canyon)
        if jump is not None and t >= jump[0]:
            jump = None
        if valid and jump is None and e["jump_rate"] > 0 and rng.random() < e["jump_rate"] * dtf:
            mag = float(np.exp(rng.uniform(math.log(50.0), math.log(500.0))))  # log-uniform
            brg = float(rng.uniform(0.0, 2 * math.pi))
            dur = float(rng.uniform(2.0, 8.0))
            jump = (t + dur, mag * math.cos(brg), mag * math.sin(brg))
            events.append(Event(t, "multipath_jump", None, "", dur * 1e3,
                                f"offset {mag:.0f} m toward {math.degrees(brg):.0f} deg"))
        if jump is not None and valid:
            err = err + np.array([jump[1], jump[2], 0.0])
        utc = t0_utc + dt.timedelta(seconds=t)
        f = Fix(t_s=t, utc=utc, time_known=had_fix or valid, valid=valid)
        if valid:
            had_fix = True
            lo_, hi_ = e["nsat"]
            if nsat_cur is None:
                nsat_cur = int(rng.integers(lo_, hi_ + 1))
            elif rng.random() < 0.05 * dtf:
                nsat_cur = int(np.clip(nsat_cur + rng.choice([-1, 1]), lo_, hi_))
            f.nsat = nsat_cur
            f.err_n, f.err_e, f.err_d = (float(c) for c in err)
            f.lat_deg = math.degrees(lat[i] + err[0] / (rm[i] + h[i]))
            f.lon_deg = math.degrees(lon[i] + err[1] / ((rn[i] + h[i]) * math.cos(lat[i])))
            f.h_m = float(h[i] - err[2])
            vel = v[i] + rng.standard_normal(3) * e["vel"]
            f.vn, f.ve, f.vd = (float(c) for c in vel)
            sn = math.hypot(sig[0], e["white"])
            se = math.hypot(sig[1], e["white"])
            sd = math.hypot(sig[2], e["white"])
            jit = float(rng.uniform(0.97, 1.03))
            f.hdop = jit * math.hypot(sn, se) / e["uere"]
            f.vdop = jit * sd / e["uere"]
            f.pdop = math.hypot(f.hdop, f.vdop)
            f.sig_n, f.sig_e, f.sig_d = sn, se, sd
            f.rms = 0.6 * e["uere"] * jit
        fixes.append(f)
        ts = max(t + float(rng.uniform(0.03, 0.06)), tx_free)   # one UART: never overlap
        for s in nmea_for_fix(f):
            ts += len(s) * byte_s
            chunks.append((int(round(ts * 1e6)), s))
        tx_free = ts
    # drop bytes that would arrive after the last epoch
    last_us = int(round(t_end * 1e6))
    chunks = [c for c in chunks if c[0] <= last_us]
    info = {"rate_hz": rate_hz, "baud": baud, "utc_start": t0_utc.isoformat().replace("+00:00", "Z"),
            "fix_epochs": nfix, "valid_fixes": int(sum(f.valid for f in fixes)),
            "ttff_s": ttff_s, "reacquisition_s": REACQ_S}
    return chunks, fixes, events, info
