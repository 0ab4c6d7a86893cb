"""Real-sensor model: LSM303DLHC accelerometer / magnetometer / temperature and L3GD20 gyroscope.

For each triad (paper eq. 1-4)::

    raw = SF * M * X + B(t) + w        M = [[1, -Mz, My], [0, 1, -Mx], [0, 0, 1]],  SF = diag(SFx, SFy, SFz)

with X the ideal signal at the sensor's own sample instant, B(t) = B0 + b_gm(t) + k_T (T(t) - T0)
(turn-on bias, first-order Gauss-Markov bias instability, linear temperature drift) and w white
noise. Noise sigma per sample = noise density * sqrt(bandwidth) with the bandwidth taken as ODR/2
(paper Table 1 densities: accel 220 ug/sqrt(Hz), gyro 0.03 dps/sqrt(Hz); at the default ODRs,
400 Hz and 380 Hz, that is 3.11 mg and 0.41 dps per sample).

Sampling: every sensor samples on its own clock (ODR, fixed random phase); the 200 Hz epoch reads the
latest completed sample (sample-and-hold), so the value the firmware sees is up to 1/ODR old. The
readings are then quantized and clipped with ibb.sensors (the header's ranges).

The equivalent calibration in the log header convention (docs/log-format.md, paper eq. 5:
X = M_c SF_c^-1 (raw - B_c)) that exactly inverts the forward model at the turn-on bias is
SF_c = SF, B_c = B0, M_c = M^-1, i.e. Mx_c = -Mx, Mz_c = -Mz, My_c = Mz*Mx - My.
"""
import dataclasses
import math

import numpy as np

from .. import sensors
from .trajectory import add_shocks, EPOCH_HZ

G0 = sensors.G0
DEG = math.pi / 180.0


@dataclasses.dataclass
class TriadModel:
    name: str
    unit: str
    odr_hz: float
    phase_s: float
    sf: np.ndarray
    m: np.ndarray          # Mx, My, Mz (rad)
    b0: np.ndarray
    noise_sigma: float     # per sample
    noise_density: float   # unit/sqrt(Hz)
    gm_sigma: float
    gm_tau_s: float
    temp_coef: np.ndarray  # unit per deg C

    def mmat(self):
        mx, my, mz = self.m
        return np.array([[1.0, -mz, my], [0.0, 1.0, -mx], [0.0, 0.0, 1.0]])

    def calibration_eq5(self):
        mx, my, mz = self.m
        return {"SF": self.sf.tolist(), "M": [-mx, mz * mx - my, -mz], "B": self.b0.tolist()}

    def to_json(self):
        return {
            "unit": self.unit, "odr_hz": self.odr_hz, "sample_phase_s": self.phase_s,
            "forward_eq1": {"SF": self.sf.tolist(), "M": self.m.tolist(), "B0": self.b0.tolist()},
            "calibration_eq5": self.calibration_eq5(),
            "noise_density": self.noise_density, "noise_sigma_per_sample": self.noise_sigma,
            "bias_gm_sigma": self.gm_sigma, "bias_gm_tau_s": self.gm_tau_s,
            "bias_temp_coef_per_degc": self.temp_coef.tolist(),
        }


@dataclasses.dataclass
class SensorSet:
    accel: TriadModel
    gyro: TriadModel
    mag: TriadModel
    temp_ambient_c: float
    temp_rise_c: float
    temp_tau_s: float
    temp_offset_c: float   # TEMP_OUT offset (LSM303DLHC: relative temperature only)
    perfect: bool

    def to_json(self):
        return {
            "model": "raw = SF*M*X + B0 + b_gm(t) + k_T*(T(t)-T0) + w (paper eq. 1-4); "
                     "M = [[1,-Mz,My],[0,1,-Mx],[0,0,1]]; calibration_eq5 inverts it in the "
                     "header convention X = M SF^-1 (raw - B) at B = B0",
            "perfect_sensors": self.perfect,
            "accel": self.accel.to_json(), "gyro": self.gyro.to_json(), "mag": self.mag.to_json(),
            "temperature": {"ambient_c": self.temp_ambient_c, "self_heating_c": self.temp_rise_c,
                            "tau_s": self.temp_tau_s, "reported_offset_c": self.temp_offset_c,
                            "T0_c": self.temp_ambient_c,
                            "law": "T(t) = ambient + self_heating*(1-exp(-t/tau)); "
                                   "TEMP_OUT/8 = T + reported_offset"},
        }


def draw_sensors(rng, header, perfect=False):
    """Draw one unit's error parameters (or a perfect unit)."""
    def ph(odr):
        return float(rng.uniform(0.0, 1.0 / odr))
    acc_odr, gyr_odr, mag_odr = header.accel_odr_hz, header.gyro_odr_hz, header.mag_odr_dhz / 10.0
    acc_dens = 220e-6 * G0
    gyr_dens = 0.03 * DEG
    mag_dens = 0.25 / math.sqrt(mag_odr / 2.0)  # ~0.25 uT per sample (datasheet-class, assumed)
    if perfect:
        z = np.zeros(3)
        o = np.ones(3)
        acc = TriadModel("accel", "m/s^2", acc_odr, ph(acc_odr), o, z, z, 0.0, 0.0, 0.0, 300.0, z)
        gyr = TriadModel("gyro", "rad/s", gyr_odr, ph(gyr_odr), o, z, z, 0.0, 0.0, 0.0, 200.0, z)
        mag = TriadModel("mag", "uT", mag_odr, ph(mag_odr), o, z, z, 0.0, 0.0, 0.0, 1.0, z)
        return SensorSet(acc, gyr, mag, 22.0, 0.0, 600.0, 0.0, True)
    acc = TriadModel(
        "accel", "m/s^2", acc_odr, ph(acc_odr),
        sf=1.0 + np.clip(rng.normal(0.0, 0.015, 3), -0.04, 0.04),
        m=np.clip(rng.normal(0.0, 0.5 * DEG, 3), -1.5 * DEG, 1.5 * DEG),
        b0=rng.uniform(-30e-3, 30e-3, 3) * G0,
        noise_sigma=acc_dens * math.sqrt(acc_odr / 2.0), noise_density=acc_dens,
        gm_sigma=0.5e-3 * G0, gm_tau_s=300.0,
        temp_coef=rng.normal(0.0, 0.3e-3 * G0, 3))
    gyr = TriadModel(
        "gyro", "rad/s", gyr_odr, ph(gyr_odr),
        sf=1.0 + np.clip(rng.normal(0.0, 0.01, 3), -0.03, 0.03),
        m=np.clip(rng.normal(0.0, 0.5 * DEG, 3), -1.5 * DEG, 1.5 * DEG),
        b0=rng.uniform(-0.6, 0.6, 3) * DEG,
        noise_sigma=gyr_dens * math.sqrt(gyr_odr / 2.0), noise_density=gyr_dens,
        gm_sigma=0.01 * DEG, gm_tau_s=200.0,
        temp_coef=rng.normal(0.0, 0.01 * DEG, 3))
    mag = TriadModel(
        "mag", "uT", mag_odr, ph(mag_odr),
        sf=1.0 + np.clip(rng.normal(0.0, 0.02, 3), -0.05, 0.05),
        m=np.clip(rng.normal(0.0, 1.0 * DEG, 3), -3 * DEG, 3 * DEG),
        b0=rng.uniform(-15.0, 15.0, 3),
        noise_sigma=mag_dens * math.sqrt(mag_odr / 2.0), noise_density=mag_dens,
        gm_sigma=0.0, gm_tau_s=1.0, temp_coef=np.zeros(3))
    return SensorSet(acc, gyr, mag, float(rng.uniform(17.0, 25.0)), 8.0, 600.0,
                     float(rng.uniform(-10.0, 0.0)), False)


def sample_times(t_epoch, odr, phase):
    """Instant of the latest sample completed at or before each epoch time."""
    j = np.floor((t_epoch - phase) * odr + 1e-9)
    return np.maximum(phase + j / odr, 0.0)


def _gauss_markov(rng, n, sigma, tau, dt):
    if sigma <= 0:
        return np.zeros((n, 3))
    from scipy.signal import lfilter
    phi = math.exp(-dt / tau)
    w = rng.standard_normal((n, 3)) * sigma * math.sqrt(1.0 - phi * phi)
    x0 = rng.standard_normal(3) * sigma
    y, _ = lfilter([1.0], [1.0, -phi], w, axis=0, zi=(phi * x0)[None, :])
    return y


def sensor_reads(truth, sset: SensorSet, rng, header):
    """Epoch reads of the three triads and the temperature, in SI, plus the ideal (error-free)
    sampled values: returns dict with t_s, accel, gyro, mag, temp_c, and ideal_accel,
    ideal_gyro, ideal_mag (the sample-and-hold values before errors)."""
    idx = truth.epoch_index()
    te = truth.t[idx]
    n = te.size
    dt = 1.0 / EPOCH_HZ
    temp = sset.temp_ambient_c + sset.temp_rise_c * (1.0 - np.exp(-te / sset.temp_tau_s))
    out = {"t_s": te, "temp_c": temp}
    # mounting: the signals are in the vehicle frame; the IMU body frame is C_vb^T of it
    c_vb = np.asarray(header.mount_c_vb, dtype=np.float64).reshape(3, 3)
    rotate = not np.allclose(c_vb, np.eye(3), atol=0.0, rtol=0.0)
    for tri, sig, shocky in ((sset.accel, truth.f_b, "accel"), (sset.gyro, truth.w_b, "gyro"),
                             (sset.mag, truth.m_b, None)):
        ts = sample_times(te, tri.odr_hz, tri.phase_s)
        x = np.stack([np.interp(ts, truth.t, sig[:, k]) for k in range(3)], axis=-1)
        if shocky == "accel":
            add_shocks(truth.shocks, ts, accel_out=x)
        elif shocky == "gyro":
            add_shocks(truth.shocks, ts, gyro_out=x)
        if rotate:
            x = x @ c_vb            # row vectors: (C_vb^T x_v)^T = x_v^T C_vb
        out["ideal_" + tri.name] = x.copy()
        if not sset.perfect:
            y = x @ (tri.mmat().T) * tri.sf[None, :]
            y += tri.b0[None, :]
            y += _gauss_markov(rng, n, tri.gm_sigma, tri.gm_tau_s, dt)
            y += (temp - sset.temp_ambient_c)[:, None] * tri.temp_coef[None, :]
            if tri.noise_sigma > 0:
                y += rng.standard_normal((n, 3)) * tri.noise_sigma
            x = y
        out[tri.name] = x
    out["temp_reported_c"] = temp + sset.temp_offset_c + (
        0.0 if sset.perfect else rng.normal(0.0, 0.05, n))
    return out


def quantize(reads, header):
    """SI reads -> IMU_DTYPE records through ibb.sensors and ibb.log."""
    from .. import log as ibblog
    acc, acc_clip = sensors.quantize_accel(reads["accel"], header.accel_fs_g, hr=header.accel_hr)
    gyr, gyr_clip = sensors.quantize_gyro(reads["gyro"], header.gyro_fs_dps)
    mag, mag_clip = sensors.quantize_mag(reads["mag"], header.mag_gain_code)
    tmp, _ = sensors.quantize_temp(reads["temp_reported_c"])
    flags = (ibblog.IMU_ACCEL_NEW | ibblog.IMU_GYRO_NEW | ibblog.IMU_MAG_NEW | ibblog.IMU_TEMP_VALID
             | ibblog.clip_flags(acc_clip, gyr_clip, mag_clip).astype(np.int64))
    t_us = np.rint(reads["t_s"] * 1e6).astype(np.int64)
    rec = ibblog.make_imu(t_us, acc.astype(np.int64), gyr.astype(np.int64), mag.astype(np.int64),
                          tmp.astype(np.int64), np.broadcast_to(flags, t_us.shape).astype(np.int64))
    stats = {"accel_clipped_epochs": int(acc_clip.any(axis=1).sum()),
             "gyro_clipped_epochs": int(gyr_clip.any(axis=1).sum()),
             "mag_clipped_epochs": int(mag_clip.any(axis=1).sum())}
    return rec, stats
