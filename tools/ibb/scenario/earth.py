"""Earth model for the scenario bench: WGS-84 ellipsoid, normal gravity, Earth and transport rates,
and a fixed geomagnetic field vector.

All functions are numpy-vectorised (scalars or arrays). Angles in radians, lengths in metres,
heights ellipsoidal (above WGS-84), frames NED (x north, y east, z down).

Sources: WGS-84 defining and derived constants and the Somigliana closed formula with the
second-order height correction are those of NIMA TR8350.2 (3rd ed.), sections 3 and 4.
"""
import math

import numpy as np

# --- WGS-84 defining constants -----------------------------------------------------------------
A = 6378137.0                      # semi-major axis, m
F = 1.0 / 298.257223563            # flattening
OMEGA_IE = 7.292115e-5             # Earth rotation rate, rad/s
GM = 3.986004418e14                # geocentric gravitational constant, m^3/s^2

# --- derived constants ---------------------------------------------------------------------------
B = A * (1.0 - F)                  # semi-minor axis
E2 = F * (2.0 - F)                 # first eccentricity squared
GAMMA_E = 9.7803253359             # normal gravity at the equator, m/s^2
GAMMA_P = 9.8321849378             # normal gravity at the poles, m/s^2
K_SOMIGLIANA = 0.00193185265241      # (b gamma_p)/(a gamma_e) - 1, TR8350.2 table 3.4
M_RATIO = OMEGA_IE ** 2 * A ** 2 * B / GM            # 0.00344978650684...


def radii(lat):
    """(R_M, R_N): meridian and prime-vertical radii of curvature at geodetic latitude lat."""
    s2 = np.sin(lat) ** 2
    w = np.sqrt(1.0 - E2 * s2)
    rn = A / w
    rm = A * (1.0 - E2) / (w * w * w)
    return rm, rn


def normal_gravity(lat, h):
    """Magnitude of normal gravity (gravitation + centrifugal) at geodetic lat and ellipsoidal
    height h: Somigliana on the ellipsoid, then the TR8350.2 eq. 4-3 second-order height
    correction  g_h = g_0 [1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2 / a^2]."""
    s2 = np.sin(lat) ** 2
    g0 = GAMMA_E * (1.0 + K_SOMIGLIANA * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) * h + 3.0 * h * h / (A * A))


def gravity_ned(lat, h):
    """Normal gravity vector in NED, shape (..., 3). The plumb line of the normal field is taken
    along the ellipsoid normal (its north component above the ellipsoid is below 1e-5 m/s^2 at
    car heights and is neglected)."""
    g = np.asarray(normal_gravity(lat, h), dtype=np.float64)
    z = np.zeros_like(g)
    return np.stack([z, z, g], axis=-1)


def earth_rate_ned(lat):
    """w_ie^n = Omega [cos lat, 0, -sin lat], shape (..., 3)."""
    lat = np.asarray(lat, dtype=np.float64)
    return np.stack([OMEGA_IE * np.cos(lat), np.zeros_like(lat), -OMEGA_IE * np.sin(lat)], axis=-1)


def transport_rate_ned(lat, h, vn, ve):
    """w_en^n = [ve/(R_N+h), -vn/(R_M+h), -ve tan(lat)/(R_N+h)], shape (..., 3)."""
    rm, rn = radii(lat)
    return np.stack([ve / (rn + h), -vn / (rm + h), -ve * np.tan(lat) / (rn + h)], axis=-1)


def geoid_separation_m(lat_deg, lon_deg):
    """Geoid height N (geoid above ellipsoid) for the NMEA GGA separation field.

    Not a geoid model: a constant -32.0 m, the EGM96 value around Montreal to about 1 m; the
    scenarios stay within tens of km of it. MSL altitude = h - N."""
    return -32.0 + 0.0 * np.asarray(lat_deg, dtype=np.float64)


# --- geomagnetic field -----------------------------------------------------------------------------
# A fixed field vector per scenario location (no spatial or secular variation: a scenario covers a
# few tens of km at most). The default is for Montreal (45.5 N, 73.6 W), rounded WMM-style values
# for 2024: total intensity 52.5 uT, inclination +69.5 deg (down), declination -13.5 deg (west).
MONTREAL_MAG_F_UT = 52.5
MONTREAL_MAG_INC_DEG = 69.5
MONTREAL_MAG_DEC_DEG = -13.5


def mag_ned_from_elements(f_ut, inc_deg, dec_deg):
    """NED field vector (uT) from total intensity, inclination (positive down) and declination
    (positive east)."""
    inc, dec = math.radians(inc_deg), math.radians(dec_deg)
    hz = f_ut * math.cos(inc)
    return np.array([hz * math.cos(dec), hz * math.sin(dec), f_ut * math.sin(inc)])


def default_mag_ned():
    return mag_ned_from_elements(MONTREAL_MAG_F_UT, MONTREAL_MAG_INC_DEG, MONTREAL_MAG_DEC_DEG)


def ned_delta_m(lat0, lon0, h0, lat, lon, h):
    """Small-offset NED metres of (lat, lon, h) from (lat0, lon0, h0), radians (local tangent plane
    with the radii at lat0; adequate within a few km)."""
    rm, rn = radii(lat0)
    return np.stack([(lat - lat0) * (rm + h0), (lon - lon0) * (rn + h0) * np.cos(lat0), -(h - h0)],
                    axis=-1)
