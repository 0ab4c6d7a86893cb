"""Ground-truth vehicle trajectory and ideal inertial signals.

A scenario is a list of segments (docs/scenarios.md). The Builder turns them, one after the other,
into kinematic profiles on an internal time grid (FS_INT, a multiple of the 200 Hz epoch):

- forward speed u(t) along the heading and lateral (sideslip) speed v(t), with their derivatives,
- heading psi(t) and yaw rate r(t),

all closed-form within each segment (smooth raised-cosine / cosine-ramped shapes), so velocities and
accelerations are exact and continuous at the segment joints. On top of those, global overlays:
road grade and bank transitions, body heave and pitch from speed bumps / potholes, suspension
pitch and roll (a 2nd-order low-pass of the longitudinal / lateral acceleration), short vibration
shocks (door slam, pothole impact, knock: zero net velocity change, evaluated in closed form at
the sensors' own sample times), and, for calibration sessions, the rotation of the unit on a table.

assemble() integrates position on the ellipsoid from the NED velocity (meridian / prime-vertical
radii, trapezoid rule) and computes the ideal body-frame signals

    f_b    = C_bn (a_n - g_n + (2 w_ie^n + w_en^n) x v_n)          specific force
    w_ib_b = w_nb^b + C_bn (w_ie^n + w_en^n)                          angular rate
    m_b    = C_bn m_n                                                 magnetic field

Frames: NED navigation frame; vehicle/body frame x forward, y right, z down; attitude as ZYX Euler
angles (yaw psi, pitch theta, roll phi), C_nb = Rz(psi) Ry(theta) Rx(phi).
The truth excludes the few-millimetre displacement and sub-0.5-degree attitude ringing of the
vibration shocks (they appear only in the sensor signals).
"""
import dataclasses
import math
from typing import List, Optional

import numpy as np

from . import earth

EPOCH_HZ = 200
OVERSAMPLE = 2                      # internal grid = 400 Hz
FS_INT = EPOCH_HZ * OVERSAMPLE
DT = 1.0 / FS_INT

KMH = 1.0 / 3.6
G0 = 9.80665
WHEELBASE_M = 2.7

# Suspension: body pitch/roll per m/s^2 of acceleration, through a 2nd-order low-pass.
SUSP_PITCH_RAD_PER_MPS2 = math.radians(0.25)   # braking -> nose down
SUSP_ROLL_RAD_PER_MPS2 = math.radians(0.35)    # right turn -> roll left (outward)
SUSP_FN_HZ = 1.5
SUSP_ZETA = 0.7
SUSP_LIMIT_RAD = math.radians(6.0)             # soft limit (tanh) for crash pulses
BUMP_TRANSMISSIBILITY = 0.6                    # share of the wheel lift reaching the body


class ScenarioError(ValueError):
    """A scenario that cannot be built: message names the segment (JSON key path)."""


# --- shape functions (x in [0, 1]) --------------------------------------------------------------

def s_curve(x):
    """Raised-cosine step: S(0)=0, S(1)=1, S'(x) = 1 - cos(2 pi x) (zero slope at both ends)."""
    return x - np.sin(2.0 * np.pi * x) / (2.0 * np.pi)


def s_curve_d(x):
    return 1.0 - np.cos(2.0 * np.pi * x)


def ramp_plateau(tau, tr, tc):
    """W(tau): cosine ramp 0->1 over tr, 1 for tc, 1->0 over tr. Returns (W, integral of W from 0).
    The full integral is tr + tc."""
    tau = np.asarray(tau, dtype=np.float64)
    w = np.zeros_like(tau)
    iw = np.zeros_like(tau)
    if tr > 0:
        a = tau < tr
        ta = tau[a]
        w[a] = 0.5 * (1.0 - np.cos(np.pi * ta / tr))
        iw[a] = 0.5 * ta - tr / (2.0 * np.pi) * np.sin(np.pi * ta / tr)
    b = (tau >= tr) & (tau < tr + tc)
    w[b] = 1.0
    iw[b] = 0.5 * tr + (tau[b] - tr)
    c = tau >= tr + tc
    if tr > 0:
        tcc = np.minimum(tau[c] - tr - tc, tr)
        w[c] = 0.5 * (1.0 + np.cos(np.pi * tcc / tr))
        iw[c] = 0.5 * tr + tc + 0.5 * tcc + tr / (2.0 * np.pi) * np.sin(np.pi * tcc / tr)
    else:
        iw[c] = tc
    return w, iw


def nsamples(duration_s):
    """Whole internal samples covering duration_s (at least 1)."""
    return max(1, int(math.ceil(duration_s * FS_INT - 1e-9)))


# --- shocks (vibration, zero net velocity change) ------------------------------------------------

@dataclasses.dataclass
class Shock:
    """A damped ring: body velocity perturbation v(tau) = (A/w) g(tau) sin(w tau) with the envelope
    g(tau) = (tau/tr) exp(1 - tau/tr), so the acceleration peaks near A and the net velocity change
    is zero (g vanishes at both ends). The same form for the angular rate (amplitude gyro)."""
    t0: float
    freq_hz: float
    rise_s: float
    accel: tuple        # body-frame peak acceleration vector, m/s^2
    gyro: tuple         # body-frame peak angular acceleration-equivalent rate, rad/s

    @property
    def length_s(self):
        return 14.0 * self.rise_s

    def accel_at(self, tau):
        """d/dtau of the velocity ring: returns the scalar shape (multiply by the amplitude)."""
        w = 2.0 * math.pi * self.freq_hz
        g = (tau / self.rise_s) * np.exp(1.0 - tau / self.rise_s)
        gd = (1.0 - tau / self.rise_s) * np.exp(1.0 - tau / self.rise_s) / self.rise_s
        return (gd * np.sin(w * tau) + w * g * np.cos(w * tau)) / w


def add_shocks(shocks, t, accel_out=None, gyro_out=None):
    """Add the shocks' accelerations / rates at sample times t (sorted) into (N,3) arrays."""
    for s in shocks:
        i0, i1 = np.searchsorted(t, [s.t0, s.t0 + s.length_s])
        if i1 <= i0:
            continue
        shape = s.accel_at(t[i0:i1] - s.t0)
        if accel_out is not None:
            accel_out[i0:i1] += shape[:, None] * np.asarray(s.accel)[None, :]
        if gyro_out is not None:
            gyro_out[i0:i1] += shape[:, None] * np.asarray(s.gyro)[None, :]


# --- rotations -------------------------------------------------------------------------------------

def quat_mul(p, q):
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw], axis=-1)


def quat_axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    h = 0.5 * angle
    s = np.sin(h)
    return np.concatenate([np.cos(h)[..., None], axis * s[..., None]], axis=-1)


def quat_to_dcm(q):
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def dcm_to_quat(c):
    """Rotation matrix (3,3) -> unit quaternion (w, x, y, z), w >= 0."""
    c = np.asarray(c, dtype=np.float64)
    tr = c[0, 0] + c[1, 1] + c[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (c[2, 1] - c[1, 2]) / s, (c[0, 2] - c[2, 0]) / s, (c[1, 0] - c[0, 1]) / s]
    elif c[0, 0] > c[1, 1] and c[0, 0] > c[2, 2]:
        s = math.sqrt(1.0 + c[0, 0] - c[1, 1] - c[2, 2]) * 2
        q = [(c[2, 1] - c[1, 2]) / s, 0.25 * s, (c[0, 1] + c[1, 0]) / s, (c[0, 2] + c[2, 0]) / s]
    elif c[1, 1] > c[2, 2]:
        s = math.sqrt(1.0 + c[1, 1] - c[0, 0] - c[2, 2]) * 2
        q = [(c[0, 2] - c[2, 0]) / s, (c[0, 1] + c[1, 0]) / s, 0.25 * s, (c[1, 2] + c[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + c[2, 2] - c[0, 0] - c[1, 1]) * 2
        q = [(c[1, 0] - c[0, 1]) / s, (c[0, 2] + c[2, 0]) / s, (c[1, 2] + c[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def euler_to_dcm(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
        np.stack([-sp, cp * sr, cp * cr], axis=-1),
    ], axis=-2)


def dcm_to_euler(c):
    """C_nb (...,3,3) -> (roll, pitch, yaw). At pitch +-90 deg (gimbal lock) roll is set to 0 and
    the whole rotation about the vertical goes into yaw."""
    roll = np.arctan2(c[..., 2, 1], c[..., 2, 2])
    pitch = -np.arcsin(np.clip(c[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(c[..., 1, 0], c[..., 0, 0])
    lock = np.abs(c[..., 2, 0]) > 1.0 - 1e-10
    roll = np.where(lock, 0.0, roll)
    yaw = np.where(lock, np.arctan2(-c[..., 0, 1], c[..., 1, 1]), yaw)
    return roll, pitch, yaw


def n2b_euler(roll, pitch, yaw, vx, vy, vz):
    """C_bn v for ZYX Euler angle arrays, component-wise (no (N,3,3) temporaries)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    x1 = cy * vx + sy * vy
    y1 = -sy * vx + cy * vy
    cp, sp = np.cos(pitch), np.sin(pitch)
    x2 = cp * x1 - sp * vz
    z2 = sp * x1 + cp * vz
    cr, sr = np.cos(roll), np.sin(roll)
    return np.stack([x2, cr * y1 + sr * z2, -sr * y1 + cr * z2], axis=-1)


def rotate_by_quat_inverse(q, v):
    """C(q)^T v for quaternion arrays q (N,4) and vectors v (N,3)."""
    c = quat_to_dcm(q)
    return np.einsum("nji,nj->ni", c, v)


# --- the builder -----------------------------------------------------------------------------------

@dataclasses.dataclass
class Event:
    t_s: float
    kind: str
    delta_v_kmh: Optional[float] = None
    direction: str = ""
    duration_ms: Optional[float] = None
    note: str = ""


@dataclasses.dataclass
class Start:
    lat_deg: float = 45.4946     # near ETS, Montreal (rue Notre-Dame / Peel)
    lon_deg: float = -73.5627
    h_m: float = -7.0            # ellipsoidal (about 25 m above MSL with the -32 m geoid)
    heading_deg: float = 60.0


DIRECTIONS = {"front": 0.0, "right": 90.0, "rear": 180.0, "left": 270.0}


class Builder:
    """Turns validated segments into kinematic chunks and overlays, in order."""

    def __init__(self, start: Start):
        self.start = start
        self.n = 0                       # samples emitted so far
        self.u = 0.0
        self.v = 0.0
        self.psi = math.radians(start.heading_deg)
        self.chunks = {k: [] for k in ("u", "du", "v", "dv", "psi", "r")}
        self.grade = 0.0
        self.bank = 0.0
        self.grade_steps = []            # (t0, T, from, to)
        self.bank_steps = []
        self.axle_bumps = []             # (t0, T, H, heave_coef, pitch_coef)
        self.shocks: List[Shock] = []
        self.pose_steps = []             # (t0, T, q_from, axis, angle) in table mode
        self.pose_q = np.array([1.0, 0.0, 0.0, 0.0])
        self.env = [(0.0, "open")]
        self.events: List[Event] = []
        self.where = ""                  # key path of the segment being built, for errors

    @property
    def t(self):
        return self.n * DT

    def fail(self, msg):
        raise ScenarioError(f"{self.where}: {msg}" if self.where else msg)

    # -- emission --
    def emit(self, n, u, du, v, dv, psi, r):
        def arr(x):
            a = np.asarray(x, dtype=np.float64)
            return np.broadcast_to(a, (n,)).copy() if a.shape != (n,) else a
        for k, x in (("u", u), ("du", du), ("v", v), ("dv", dv), ("psi", psi), ("r", r)):
            self.chunks[k].append(arr(x))
        self.n += n

    def tau(self, n):
        return np.arange(n) * DT

    def hold(self, duration_s):
        """Constant speed and heading (standstill when u = 0)."""
        n = nsamples(duration_s)
        self.emit(n, self.u, 0.0, self.v, 0.0, self.psi, 0.0)

    def change_speed(self, to, peak_accel):
        """Raised-cosine acceleration from u to `to`, peak |a| = peak_accel."""
        du_tot = to - self.u
        if abs(du_tot) < 1e-9:
            return
        n = nsamples(2.0 * abs(du_tot) / peak_accel)
        T = n * DT
        x = self.tau(n) / T
        u = self.u + du_tot * s_curve(x)
        a = du_tot / T * s_curve_d(x)
        self.emit(n, u, a, self.v, 0.0, self.psi, 0.0)
        self.u = to

    def brake_plateau(self, to, decel, ramp_s):
        """Jerk-limited braking (cosine ramps, plateau at decel) from u to `to` (< u)."""
        dv = self.u - to
        tr = min(ramp_s, dv / decel)
        nr = max(1, int(round(tr * FS_INT)))
        tr = nr * DT
        tc = dv / decel - tr
        nc = max(0, int(math.ceil(tc * FS_INT)))
        tc = nc * DT
        amp = dv / (tr + tc)
        n = 2 * nr + nc
        w, iw = ramp_plateau(self.tau(n), tr, tc)
        self.emit(n, self.u - amp * iw, -amp * w, self.v, 0.0, self.psi, 0.0)
        self.u = to
        return n * DT, amp

    def yaw_change(self, dpsi, r_max, ramp_s):
        """Change heading by dpsi at constant speed with yaw rate plateau r_max."""
        area = abs(dpsi) / r_max            # tr + tc
        tr = min(ramp_s, area)
        nr = max(1, int(round(tr * FS_INT)))
        tr = nr * DT
        nc = max(0, int(round((area - tr) * FS_INT)))
        tc = nc * DT
        rpk = dpsi / (tr + tc)
        n = 2 * nr + nc
        w, iw = ramp_plateau(self.tau(n), tr, tc)
        self.emit(n, self.u, 0.0, self.v, 0.0, self.psi + rpk * iw, rpk * w)
        self.psi += dpsi
        return n * DT, abs(rpk)

    def set_env(self, kind):
        prev = self.env[-1][1]
        if kind == prev:
            return
        if self.env[-1][0] == self.t:
            self.env[-1] = (self.t, kind)
        else:
            self.env.append((self.t, kind))
        if prev in ("tunnel", "canyon", "viaduct", "indoor"):
            self.events.append(Event(self.t, f"{prev}_end"))
        if kind in ("tunnel", "canyon", "viaduct", "indoor"):
            self.events.append(Event(self.t, f"{kind}_start"))

    # -- segments (validated parameters in p) --
    def seg_stop(self, p):
        if self.u > 0:
            self.change_speed(0.0, p["decel_mps2"])
        elif self.u < 0:
            self.change_speed(0.0, p["decel_mps2"])
        self.hold(p["duration_s"])

    def seg_accelerate(self, p):
        to = p["to_kmh"] * KMH
        self.change_speed(to, p["accel_mps2"])

    def seg_cruise(self, p):
        if p.get("distance_m") is not None:
            if self.u <= 0.1:
                self.fail("cruise by distance needs a speed (accelerate first)")
            self.hold(p["distance_m"] / self.u)
        else:
            self.hold(p["duration_s"])

    def seg_turn(self, p):
        if self.u < 0.5:
            self.fail("turn needs a speed of at least 0.5 m/s (accelerate first)")
        dpsi = math.radians(p["angle_deg"])
        r_max = self.u / p["radius_m"]
        t0 = self.t
        T, rpk = self.yaw_change(dpsi, r_max, p["ramp_s"])
        alat = self.u * rpk
        if alat >= p["hard_cornering_mps2"]:
            self.events.append(Event(t0, "hard_cornering", None, "right" if dpsi > 0 else "left",
                                     T * 1e3, f"peak lateral {alat / G0:.2f} g, radius {p['radius_m']:g} m"))

    def seg_lane_change(self, p):
        if self.u < 2.0:
            self.fail("lane_change needs a speed of at least 2 m/s")
        n = nsamples(p["duration_s"])
        T = n * DT
        x = self.tau(n) / T
        d = p["offset_m"]
        q = d / (T * self.u) * (1.0 - np.cos(2 * np.pi * x))
        qd = d / (T * self.u) * (2 * np.pi / T) * np.sin(2 * np.pi * x)
        self.emit(n, self.u, 0.0, self.v, 0.0, self.psi + np.arctan(q), qd / (1.0 + q * q))

    def seg_harsh_braking(self, p):
        to = p["to_kmh"] * KMH
        if to >= self.u:
            self.fail(f"harsh_braking to {p['to_kmh']} km/h from {self.u / KMH:.1f} km/h is no braking")
        t0 = self.t
        u0 = self.u
        T, amp = self.brake_plateau(to, p["decel_g"] * G0, p["ramp_s"])
        self.events.append(Event(t0, "harsh_braking", (u0 - to) / KMH, "front", T * 1e3,
                                 f"peak {amp / G0:.2f} g from {u0 / KMH:.0f} km/h"))
        if to == 0.0 and p["hold_s"] > 0:
            self.hold(p["hold_s"])

    def _axle_bump(self, height, length_m, kind):
        if self.u < 0.5:
            self.fail(f"{kind} needs a speed of at least 0.5 m/s")
        T = length_m / self.u
        delay = WHEELBASE_M / self.u
        k = BUMP_TRANSMISSIBILITY
        t0 = self.t
        self.axle_bumps.append((t0, T, height, 0.5 * k, k / WHEELBASE_M))
        self.axle_bumps.append((t0 + delay, T, height, 0.5 * k, -k / WHEELBASE_M))
        return t0, T, delay

    def seg_speed_bump(self, p):
        t0, T, delay = self._axle_bump(p["height_m"], p["length_m"], "speed_bump")
        for td in (0.0, delay):
            self.shocks.append(Shock(t0 + td, 11.0, 0.012, (0.0, 0.0, -p["shock_g"] * G0),
                                     (0.0, 0.15, 0.0)))
        self.events.append(Event(t0, "speed_bump", None, "", (T + delay) * 1e3,
                                 f"height {p['height_m'] * 100:.0f} cm at {self.u / KMH:.0f} km/h"))
        self.hold(T + delay + 0.5)

    def seg_pothole(self, p):
        t0, T, delay = self._axle_bump(-p["depth_m"], p["length_m"], "pothole")
        for i, td in enumerate((0.0, delay)):
            g = p["peak_g"] * G0 * (1.0 if i == 0 else 0.7)
            side = 1.0 if p["side"] == "right" else -1.0
            self.shocks.append(Shock(t0 + td + T, 13.0, 0.01, (0.08 * g, 0.05 * side * g, -g),
                                     (side * 0.4, 0.25, 0.0)))
        self.events.append(Event(t0, "pothole", None, p["side"], (T + delay + 0.15) * 1e3,
                                 f"depth {p['depth_m'] * 100:.0f} cm, peak {p['peak_g']:.1f} g vertical"))
        self.hold(T + delay + 0.5)

    def seg_door_slam(self, p):
        if abs(self.u) > 0.01:
            self.fail("door_slam needs standstill (stop first)")
        side = 1.0 if p["side"] == "right" else -1.0
        g = p["peak_g"] * G0
        t0 = self.t + 0.5
        self.shocks.append(Shock(t0, 28.0, 0.006, (0.2 * g, -side * g, 0.35 * g),
                                 (side * 0.6, 0.1, 0.15)))
        self.events.append(Event(t0, "door_slam", None, p["side"], 14 * 6.0, f"peak {p['peak_g']:.1f} g"))
        self.hold(max(1.0, p["hold_s"]))

    def seg_knock(self, p):
        ax = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1), "-x": (-1, 0, 0), "-y": (0, -1, 0),
              "-z": (0, 0, -1)}[p["axis"]]
        g = p["peak_g"] * G0
        t0 = self.t + 0.2
        self.shocks.append(Shock(t0, 70.0, 0.003, tuple(g * a for a in ax),
                                 tuple(2.0 * a for a in (ax[1], ax[2], ax[0]))))
        self.events.append(Event(t0, "unit_knock", None, p["axis"], 14 * 3.0,
                                 f"peak {p['peak_g']:.0f} g on the unit, mounting unchanged"))
        self.hold(max(0.5, p["hold_s"]))

    def seg_collision(self, p):
        dv = p["delta_v_kmh"] * KMH
        ang = math.radians(p["angle_deg"])
        dvx, dvy = -math.cos(ang) * dv, -math.sin(ang) * dv
        n = nsamples(p["duration_ms"] * 1e-3)
        T = n * DT
        tau = self.tau(n)
        if p["shape"] == "haversine":
            amp = 2.0 * dv / T
            shape = np.sin(np.pi * tau / T) ** 2
            cum = (tau / 2.0 - T * np.sin(2 * np.pi * tau / T) / (4 * np.pi)) * amp
        else:
            amp = math.pi * dv / (2.0 * T)
            shape = np.sin(np.pi * tau / T)
            cum = amp * T / math.pi * (1.0 - np.cos(np.pi * tau / T))
        a = amp * shape
        frac = cum / dv
        t0 = self.t
        u0 = self.u
        # No rotation during the pulse: the body-frame and the inertial delta-V are then the same
        # vector, the one in the events file.
        self.emit(n, self.u + dvx * frac, (dvx / dv) * a, self.v + dvy * frac, (dvy / dv) * a,
                  self.psi, 0.0)
        self.u += dvx
        self.v += dvy
        self.events.append(Event(t0, "collision", p["delta_v_kmh"], p["direction"], T * 1e3,
                                 f"{p['shape']} pulse, peak {amp / G0:.1f} g, speed before "
                                 f"{u0 / KMH:.1f} km/h"))
        # post-crash: tyres scrub the sideslip; the driver brakes to a stop (or drives on)
        self.after_crash(p)

    def after_crash(self, p):
        """Post-crash: the tyres scrub the sideslip (peak 6 m/s^2) while a side impact yaws the car
        (0.9 deg per m/s of lateral delta-V, nose turning with the push); the driver brakes to a
        stop (peak 4 m/s^2) or drives on."""
        stop = p["then"] == "stop"
        u_to = 0.0 if stop else max(self.u, 0.0)
        tl = 2.0 * abs(self.v) / 6.0
        tu = 2.0 * abs(self.u - u_to) / 4.0
        T = max(tl, tu)
        if T > 0:
            n = nsamples(T)
            tau = self.tau(n)
            dpsi = math.radians(0.9) * self.v
            psi = self.psi + dpsi * s_curve(tau / (n * DT))
            r = dpsi / (n * DT) * s_curve_d(tau / (n * DT))
            u = np.full(n, u_to)
            du = np.zeros(n)
            v = np.zeros(n)
            dv = np.zeros(n)
            if tu > 0:
                nu = nsamples(tu)
                Tu = nu * DT
                x = tau[:nu] / Tu
                u[:nu] = self.u + (u_to - self.u) * s_curve(x)
                du[:nu] = (u_to - self.u) / Tu * s_curve_d(x)
            if tl > 0:
                nl = nsamples(tl)
                Tl = nl * DT
                x = tau[:nl] / Tl
                v[:nl] = self.v * (1.0 - s_curve(x))
                dv[:nl] = -self.v / Tl * s_curve_d(x)
            self.emit(n, u, du, v, dv, psi, r)
            self.u, self.v = u_to, 0.0
            self.psi += dpsi
        if stop:
            self.hold(p["rest_s"])

    def seg_env(self, p):
        self.set_env(p["env"])

    def seg_road(self, p):
        T = max(DT, p["transition_s"])
        g = math.atan(p["grade_pct"] / 100.0)
        b = math.radians(p["bank_deg"])
        if g != self.grade:
            self.grade_steps.append((self.t, T, self.grade, g))
            self.grade = g
        if b != self.bank:
            self.bank_steps.append((self.t, T, self.bank, b))
            self.bank = b

    def seg_pose(self, p):
        if abs(self.u) > 0.01:
            self.fail("pose needs standstill (the unit is on a table)")
        d = np.asarray(p["down"], dtype=np.float64)
        d = d / np.linalg.norm(d)
        # C_x (unit -> table) with C_x d = e_z: rotate d onto e_z by the shortest rotation, then spin
        # about the vertical by yaw_deg.
        ez = np.array([0.0, 0.0, 1.0])
        ax = np.cross(d, ez)
        s = np.linalg.norm(ax)
        c = float(np.dot(d, ez))
        if s < 1e-12:
            q0 = np.array([1.0, 0, 0, 0]) if c > 0 else np.array([0.0, 1.0, 0, 0])
        else:
            q0 = quat_axis_angle(ax / s, math.atan2(s, c))
        q1 = quat_mul(quat_axis_angle(ez, math.radians(p["yaw_deg"])), q0)
        # relative rotation in the unit's own frame: q1 = q_from * q_rel
        qf = self.pose_q
        qrel = quat_mul(qf * np.array([1, -1, -1, -1]), q1)
        if qrel[0] < 0:
            qrel = -qrel
        sv = np.linalg.norm(qrel[1:])
        angle = 2.0 * math.atan2(sv, qrel[0])
        if angle > 1e-9:
            axis = qrel[1:] / sv
            T = max(p["rotate_s"], 2.0 * angle / math.radians(p["max_rate_dps"]))
            n = nsamples(T)
            self.pose_steps.append((self.t, n * DT, qf.copy(), axis, angle))
            self.hold(n * DT)
        self.pose_q = q1
        self.hold(p["hold_s"])

    # -- assembly --
    def build(self, segments, t_max=None):
        for i, seg in enumerate(segments):
            self.where = f"segments[{i}] ({seg['type']})"
            getattr(self, "seg_" + seg["type"])(seg)
            if t_max is not None and self.t >= t_max:
                break
        self.where = ""
        return self


# --- truth -------------------------------------------------------------------------------------------

@dataclasses.dataclass
class Truth:
    t: np.ndarray            # internal grid, s
    lat: np.ndarray          # rad
    lon: np.ndarray
    h: np.ndarray
    v_n: np.ndarray          # (N,3) NED
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    f_b: np.ndarray          # (N,3) ideal specific force, m/s^2
    w_b: np.ndarray          # (N,3) ideal angular rate w_ib^b, rad/s
    m_b: np.ndarray          # (N,3) magnetic field, uT
    shocks: List[Shock]
    pose_q: Optional[np.ndarray]   # (N,4) unit->vehicle rotation (table mode) or None
    events: List[Event]
    env: list
    start: Start
    speed: np.ndarray        # forward speed u, m/s

    @property
    def duration_s(self):
        return float(self.t[-1]) if self.t.size else 0.0

    def epoch_index(self):
        """Indices of the 200 Hz epochs in the internal grid."""
        return np.arange(0, self.t.size, OVERSAMPLE)


def _steps(t, steps, v0):
    """Smooth (raised-cosine) piecewise transitions: value and derivative on t."""
    val = np.full(t.shape, v0, dtype=np.float64)
    der = np.zeros(t.shape)
    for t0, T, a, b in steps:
        x = np.clip((t - t0) / T, 0.0, 1.0)
        inside = (t > t0) & (t < t0 + T)
        val = np.where(t >= t0, a + (b - a) * (0.5 - 0.5 * np.cos(np.pi * x)), val)
        der = np.where(inside, (b - a) * 0.5 * np.pi / T * np.sin(np.pi * x), der)
    return val, der


def _lowpass2(x, fn_hz, zeta, fs):
    """2nd-order low-pass (bilinear transform), starting at rest; returns y."""
    from scipy.signal import bilinear, lfilter
    wn = 2 * math.pi * fn_hz
    b, a = bilinear([wn * wn], [1.0, 2 * zeta * wn, wn * wn], fs)
    return lfilter(b, a, x)


def _cumtrapz(x):
    return np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * DT)])


def road_vibration(u, rng, roughness=1.0):
    """Road-induced body vibration while moving: (heave accel, heave rate, heave, roll rate, roll,
    pitch rate, pitch), up positive. Band-limited noise (heave 8-20 Hz, roll/pitch 5-15 Hz,
    2nd-order Butterworth band-pass: zero at DC, so the integrated velocity and displacement stay
    bounded) scaled by min(1, |u| / 50 km/h): RMS at full scale 0.25 m/s^2 vertical and 0.4 deg/s
    in roll and pitch. Integrated on the grid, so truth and signals stay consistent."""
    from scipy.signal import butter, sosfilt
    n = u.size
    env = roughness * np.clip(np.abs(u) / (50.0 * KMH), 0.0, 1.0)
    out = []
    for band, rms in (((8.0, 20.0), VIB_HEAVE_MPS2), ((5.0, 15.0), VIB_RATE_RADS),
                      ((5.0, 15.0), VIB_RATE_RADS)):
        sos = butter(2, band, btype="bandpass", fs=FS_INT, output="sos")
        x = sosfilt(sos, rng.standard_normal(n + 4000))[4000:]   # past the filter's start-up
        x *= rms / max(np.std(x), 1e-12) * env
        out.append(x)
    a, rr, pr = out
    v = _cumtrapz(a)
    return a, v, _cumtrapz(v), rr, _cumtrapz(rr), pr, _cumtrapz(pr)


VIB_HEAVE_MPS2 = 0.25
VIB_RATE_RADS = math.radians(0.4)


def assemble(builder: Builder, mag_ned=None, t_max=None, progress=None, vib_rng=None,
             roughness=1.0) -> Truth:
    ch = {k: np.concatenate(v) if v else np.zeros(1) for k, v in builder.chunks.items()}
    # close with one final sample so the last state is on the grid
    for k in ch:
        last = {"u": builder.u, "v": builder.v, "psi": builder.psi}.get(k, 0.0)
        ch[k] = np.append(ch[k], last)
    n = ch["u"].size
    if t_max is not None:
        n = min(n, int(round(t_max * FS_INT)) + 1)
        for k in ch:
            ch[k] = ch[k][:n]
    t = np.arange(n) * DT
    u, du, v, dv, psi, r = (ch[k] for k in ("u", "du", "v", "dv", "psi", "r"))
    if progress:
        progress("kinematics")

    grade, dgrade = _steps(t, builder.grade_steps, 0.0)
    bank, dbank = _steps(t, builder.bank_steps, 0.0)

    # body heave (up) and pitch from axle bumps: each s(tau) = H sin^2(pi tau / T)
    eup = np.zeros(n)
    deup = np.zeros(n)
    ddeup = np.zeros(n)
    pb = np.zeros(n)
    dpb = np.zeros(n)
    for t0, T, H, kh, kp in builder.axle_bumps:
        i0, i1 = np.searchsorted(t, [t0, t0 + T])
        if i1 <= i0:
            continue
        tau = t[i0:i1] - t0
        w = np.pi / T
        s = H * np.sin(w * tau) ** 2
        sd = H * w * np.sin(2 * w * tau)
        sdd = 2 * H * w * w * np.cos(2 * w * tau)
        eup[i0:i1] += kh * s
        deup[i0:i1] += kh * sd
        ddeup[i0:i1] += kh * sdd
        pb[i0:i1] += kp * s
        dpb[i0:i1] += kp * sd

    # suspension pitch / roll from the body-frame horizontal accelerations
    ax = du - r * v
    ay = dv + r * u
    lim = SUSP_LIMIT_RAD
    ps = lim * np.tanh(SUSP_PITCH_RAD_PER_MPS2 * _lowpass2(ax, SUSP_FN_HZ, SUSP_ZETA, FS_INT) / lim)
    rs = -lim * np.tanh(SUSP_ROLL_RAD_PER_MPS2 * _lowpass2(ay, SUSP_FN_HZ, SUSP_ZETA, FS_INT) / lim)
    dps = np.gradient(ps, DT)
    drs = np.gradient(rs, DT)

    roll = bank + rs
    pitch = grade + ps + pb
    droll = dbank + drs
    dpitch = dgrade + dps + dpb
    if vib_rng is not None and roughness > 0:
        va, vv, vz, vrr, vr, vpr, vp = road_vibration(u, vib_rng, roughness)
        ddeup += va
        deup += vv
        eup += vz
        roll = roll + vr
        droll = droll + vrr
        pitch = pitch + vp
        dpitch = dpitch + vpr
        del va, vv, vz, vrr, vr, vpr, vp
    yaw = psi

    # NED velocity and its derivative (closed form from the kinematic profiles)
    cg, sg = np.cos(grade), np.sin(grade)
    uh = u * cg
    duh = du * cg - u * sg * dgrade
    cpsi, spsi = np.cos(psi), np.sin(psi)
    vn = uh * cpsi - v * spsi
    ve = uh * spsi + v * cpsi
    vd = -u * sg - deup
    an = duh * cpsi - uh * r * spsi - dv * spsi - v * r * cpsi
    ae = duh * spsi + uh * r * cpsi + dv * cpsi - v * r * spsi
    ad = -du * sg - u * cg * dgrade - ddeup
    del uh, duh, cpsi, spsi
    if progress:
        progress("velocity")

    # position on the ellipsoid: trapezoid rule, radii re-evaluated on the integrated path
    st = builder.start
    lat0, lon0 = math.radians(st.lat_deg), math.radians(st.lon_deg)
    h = st.h_m - np.concatenate([[0.0], np.cumsum(0.5 * (vd[1:] + vd[:-1]) * DT)])
    lat = np.full(n, lat0)
    for _ in range(3):
        rm, rn = earth.radii(lat)
        dl = vn / (rm + h)
        lat = lat0 + np.concatenate([[0.0], np.cumsum(0.5 * (dl[1:] + dl[:-1]) * DT)])
    rm, rn = earth.radii(lat)
    dlon = ve / ((rn + h) * np.cos(lat))
    lon = lon0 + np.concatenate([[0.0], np.cumsum(0.5 * (dlon[1:] + dlon[:-1]) * DT)])
    del dl, dlon
    if progress:
        progress("position")

    # rates: w_nb^b from the Euler angle rates; Earth and transport rates in NED
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    wnb = np.stack([droll - r * sp, dpitch * cr + r * sr * cp, -dpitch * sr + r * cr * cp], axis=-1)
    wie = earth.earth_rate_ned(lat)
    wen = earth.transport_rate_ned(lat, h, vn, ve)
    win = wie + wen
    w_b = wnb + n2b_euler(roll, pitch, yaw, win[:, 0], win[:, 1], win[:, 2])
    # specific force
    g = earth.normal_gravity(lat, h)
    cor = 2.0 * wie + wen
    vx = np.stack([vn, ve, vd], axis=-1)
    cx = np.cross(cor, vx)
    fn = an + cx[:, 0]
    fe = ae + cx[:, 1]
    fd = ad + cx[:, 2] - g
    f_b = n2b_euler(roll, pitch, yaw, fn, fe, fd)
    del cx, cor, win, wen, wie, fn, fe, fd
    mag_ned = earth.default_mag_ned() if mag_ned is None else np.asarray(mag_ned, dtype=np.float64)
    m_b = n2b_euler(roll, pitch, yaw, np.full(n, mag_ned[0]), np.full(n, mag_ned[1]),
                    np.full(n, mag_ned[2]))
    if progress:
        progress("signals")

    pose_q = None
    if builder.pose_steps or np.any(builder.pose_q != np.array([1.0, 0, 0, 0])):
        # table mode: the unit is rotated by C_x relative to the (stationary) vehicle frame
        pose_q = np.tile(np.array([1.0, 0, 0, 0]), (n, 1))
        wx = np.zeros((n, 3))
        for t0, T, qf, axis, angle in builder.pose_steps:
            i0, i1 = np.searchsorted(t, [t0, t0 + T])
            x = (t[i0:i1] - t0) / T
            qr = quat_axis_angle(np.broadcast_to(axis, (i1 - i0, 3)), angle * s_curve(x))
            pose_q[i0:i1] = quat_mul(np.broadcast_to(qf, (i1 - i0, 4)), qr)
            wx[i0:i1] = axis[None, :] * (angle / T * s_curve_d(x))[:, None]
            pose_q[i1:] = quat_mul(qf, quat_axis_angle(axis, angle))  # held until the next step
        f_b = rotate_by_quat_inverse(pose_q, f_b)
        w_b = rotate_by_quat_inverse(pose_q, w_b) + wx
        m_b = rotate_by_quat_inverse(pose_q, m_b)
        c_total = np.einsum("nij,njk->nik", euler_to_dcm(roll, pitch, yaw), quat_to_dcm(pose_q))
        roll, pitch, yaw = dcm_to_euler(c_total)

    env = [(t0, k) for t0, k in builder.env if t0 <= t[-1]]
    events = [e for e in builder.events if e.t_s <= t[-1]]
    shocks = [s for s in builder.shocks if s.t0 <= t[-1]]
    return Truth(t=t, lat=lat, lon=lon, h=h, v_n=vx, roll=roll, pitch=pitch,
                 yaw=np.angle(np.exp(1j * yaw)), f_b=f_b, w_b=w_b, m_b=m_b, shocks=shocks,
                 pose_q=pose_q, events=events, env=env, start=st, speed=u)


def path_length_m(truth: Truth):
    """Horizontal path length from the truth velocity (trapezoid)."""
    sp = np.hypot(truth.v_n[:, 0], truth.v_n[:, 1])
    return float(np.sum(0.5 * (sp[1:] + sp[:-1])) * DT)
