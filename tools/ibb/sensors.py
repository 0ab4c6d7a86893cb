"""Sensor scale tables and quantizers, matching docs/log-format.md and the drivers in drivers/.

Everything is numpy-vectorised: inputs may be scalars or arrays of any shape; triads are arrays
whose last axis has length 3.

Rounding is np.rint (round half to even), the same as C lrintf() in the default rounding mode.
"""
import math

import numpy as np

G0 = 9.80665  # m/s^2 per g (standard gravity)

# Accelerometer sensitivity in mg per 12-bit LSB, by full scale in g [Linux st_accel, hardware.md].
ACCEL_MG_PER_LSB12 = {2: 1, 4: 2, 8: 4, 16: 12}

# Gyroscope sensitivity in mdps per LSB, by full scale in dps (L3GD20, hardware.md).
GYRO_MDPS_PER_LSB = {250: 8.75, 500: 17.5, 2000: 70}

# Magnetometer gain in LSB/gauss (X, Y, Z) by CRB_REG_M GN code (1 = +-1.3 gauss ... 7 = +-8.1 gauss).
# Only the 1.3 gauss row is in the project's hardware.md; the other rows are the LSM303DLHC
# datasheet gain table (as used by Linux st_magn) and are unverified on our parts.
MAG_GAIN_LSB_PER_GAUSS = {
    1: (1100, 1100, 980),
    2: (855, 855, 760),
    3: (670, 670, 600),
    4: (450, 450, 400),
    5: (400, 400, 355),
    6: (330, 330, 295),
    7: (230, 230, 205),
}
MAG_FULL_SCALE_GAUSS = {1: 1.3, 2: 1.9, 3: 2.5, 4: 4.0, 5: 4.7, 6: 5.6, 7: 8.1}

ACCEL_FS_G = tuple(sorted(ACCEL_MG_PER_LSB12))
GYRO_FS_DPS = tuple(sorted(GYRO_MDPS_PER_LSB))

MAG_OVERFLOW = -4096       # what the chip reports for an axis that overflowed
TEMP_COUNTS_PER_DEGC = 8   # LSM303DLHC TEMP_OUT, 12-bit, offset unreliable

I12_MIN, I12_MAX = -2048, 2047
I10_MIN, I10_MAX = -512, 511
I16_MIN, I16_MAX = -32768, 32767


def _check(table, key, what):
    if key not in table:
        raise ValueError(f"unsupported {what} {key!r} (supported: {', '.join(str(k) for k in sorted(table))})")


def accel_mps2_per_count(fs_g):
    """m/s^2 per count of the 16-bit left-justified OUT_X/Y/Z_A register value."""
    _check(ACCEL_MG_PER_LSB12, fs_g, "accelerometer full scale (g)")
    return ACCEL_MG_PER_LSB12[fs_g] / 16.0 * G0 * 1e-3


def gyro_rads_per_count(fs_dps):
    """rad/s per count of OUT_X/Y/Z."""
    _check(GYRO_MDPS_PER_LSB, fs_dps, "gyroscope full scale (dps)")
    return GYRO_MDPS_PER_LSB[fs_dps] * 1e-3 * math.pi / 180.0


def mag_ut_per_count(code):
    """(x, y, z) microtesla per count for a CRB_REG_M gain code (1 gauss = 100 uT)."""
    _check(MAG_GAIN_LSB_PER_GAUSS, code, "magnetometer gain code")
    return tuple(100.0 / g for g in MAG_GAIN_LSB_PER_GAUSS[code])


def _finite(x, what):
    x = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{what}: non-finite value")
    return x


def _sat(counts, lo, hi):
    """Clip to [lo, hi]; flag values that reached or passed the limits (what a driver sees as
    'sat at full scale')."""
    clipped = (counts <= lo) | (counts >= hi)
    return np.clip(counts, lo, hi), clipped


def quantize_accel(mps2, fs_g, hr=True):
    """SI -> (int16 register values, clipped).

    hr=True: 12-bit high-resolution mode, round to the 12-bit LSB, clip to -2048..2047, shift left 4.
    hr=False: normal mode, taken as 10-bit with the same full scale (4 x the 12-bit LSB, -512..511,
    shifted left 6), as drivers/lsm303dlhc.c assumes; the DLHC datasheet is not explicit about it.
    """
    x = _finite(mps2, "accel") / (accel_mps2_per_count(fs_g) * 16.0)  # in 12-bit LSBs
    if hr:
        c, clipped = _sat(np.rint(x), I12_MIN, I12_MAX)
        return (c.astype(np.int16) << 4).astype(np.int16), clipped
    c, clipped = _sat(np.rint(x / 4.0), I10_MIN, I10_MAX)
    return (c.astype(np.int16) << 6).astype(np.int16), clipped


def quantize_gyro(rads, fs_dps):
    """SI -> (int16 counts, clipped): 16-bit two's complement."""
    x = _finite(rads, "gyro") / gyro_rads_per_count(fs_dps)
    c, clipped = _sat(np.rint(x), I16_MIN, I16_MAX)
    return c.astype(np.int16), clipped


def quantize_mag(ut, code):
    """uT triads (last axis 3) -> (int16 counts, clipped). An axis outside -2048..2047 reads -4096
    (the chip's overflow value) and is flagged."""
    x = _finite(ut, "mag")
    if x.shape[-1:] != (3,):
        raise ValueError("mag: last axis must have length 3")
    c = np.rint(x / np.asarray(mag_ut_per_count(code)))
    clipped = (c < I12_MIN) | (c > I12_MAX)
    c = np.where(clipped, MAG_OVERFLOW, c)
    return c.astype(np.int16), clipped


def quantize_temp(deg_c):
    """deg C -> (int16 counts, clipped): 8 counts per deg C, 12-bit."""
    x = _finite(deg_c, "temp") * TEMP_COUNTS_PER_DEGC
    c, clipped = _sat(np.rint(x), I12_MIN, I12_MAX)
    return c.astype(np.int16), clipped


# ---- inverse: counts -> SI -------------------------------------------------------------------

def accel_counts_to_mps2(counts, fs_g):
    return np.asarray(counts, dtype=np.float64) * accel_mps2_per_count(fs_g)


def gyro_counts_to_rads(counts, fs_dps):
    return np.asarray(counts, dtype=np.float64) * gyro_rads_per_count(fs_dps)


def mag_counts_to_ut(counts, code):
    """Counts -> uT; overflowed axes (-4096) become NaN."""
    c = np.asarray(counts)
    out = c.astype(np.float64) * np.asarray(mag_ut_per_count(code))
    return np.where(c == MAG_OVERFLOW, np.nan, out)


def temp_counts_to_degc(counts):
    return np.asarray(counts, dtype=np.float64) / TEMP_COUNTS_PER_DEGC


def counts_to_si(imu, header):
    """Decode IMU counts (a structured array from log.read_log) with a log.Header's ranges.
    Returns a dict of float64 arrays: accel (m/s^2), gyro (rad/s), mag (uT, NaN on overflow or
    when there is no magnetometer), temp (deg C)."""
    out = {
        "t_s": np.asarray(imu["t_us"], dtype=np.float64) * 1e-6,
        "accel": accel_counts_to_mps2(imu["accel"], header.accel_fs_g),
        "gyro": gyro_counts_to_rads(imu["gyro"], header.gyro_fs_dps),
        "temp": temp_counts_to_degc(imu["temp"]),
    }
    if header.mag_gain_code in MAG_GAIN_LSB_PER_GAUSS:
        out["mag"] = mag_counts_to_ut(imu["mag"], header.mag_gain_code)
    else:
        out["mag"] = np.full(np.shape(imu["mag"]), np.nan)
    return out
