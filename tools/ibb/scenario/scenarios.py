"""Scenario descriptions: the segment schema (validation with JSON key paths) and the built-in
scenarios. docs/scenarios.md documents both."""
import math

import numpy as np

from .gnss_model import ENV_NAMES
from .trajectory import DIRECTIONS, KMH, Builder, ScenarioError, Start

REQ = object()   # required parameter marker


def _num(lo=None, hi=None, lo_open=False, nonzero=False):
    def check(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return "expected a number"
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return f"must be {'>' if lo_open else '>='} {lo}"
        if hi is not None and v > hi:
            return f"must be <= {hi}"
        if nonzero and v == 0:
            return "must not be 0"
        return None
    return check


def _choice(*opts):
    def check(v):
        if v not in opts:
            return f"must be one of {', '.join(opts)}"
        return None
    return check


def _vec3(v):
    if (not isinstance(v, (list, tuple)) or len(v) != 3
            or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in v)):
        return "expected a list of 3 numbers"
    if math.sqrt(sum(c * c for c in v)) < 1e-6:
        return "must not be the zero vector"
    return None


SEGMENTS = {
    "stop": {"duration_s": (_num(0, 36000), 5.0), "decel_mps2": (_num(0.1, 12, lo_open=True), 2.5)},
    "accelerate": {"to_kmh": (_num(0, 200), REQ), "accel_mps2": (_num(0.1, 10), 2.0)},
    "decelerate": {"to_kmh": (_num(0, 200), REQ), "accel_mps2": (_num(0.1, 10), 2.5)},
    "cruise": {"duration_s": (_num(0, 36000), None), "distance_m": (_num(0, 1e6), None)},
    "turn": {"angle_deg": (_num(-720, 720, nonzero=True), REQ), "radius_m": (_num(3, 5000), 15.0),
             "ramp_s": (_num(0.05, 10), 1.0), "hard_cornering_mps2": (_num(0.5, 20), 3.9)},
    "lane_change": {"offset_m": (_num(-10, 10, nonzero=True), 3.5), "duration_s": (_num(1, 20), 4.0)},
    "harsh_braking": {"decel_g": (_num(0.1, 1.2), 0.85), "to_kmh": (_num(0, 200), 0.0),
                      "ramp_s": (_num(0.05, 1.0), 0.25), "hold_s": (_num(0, 600), 2.0)},
    "speed_bump": {"height_m": (_num(0.01, 0.3), 0.08), "length_m": (_num(0.3, 10), 3.7),
                   "shock_g": (_num(0, 3), 0.3)},
    "pothole": {"depth_m": (_num(0.01, 0.3), 0.05), "length_m": (_num(0.2, 3), 0.6),
                "peak_g": (_num(0.1, 5), 1.2), "side": (_choice("left", "right"), "right")},
    "collision": {"delta_v_kmh": (_num(0.5, 100), REQ),
                  "direction": (_choice(*DIRECTIONS), "front"),
                  "angle_deg": (_num(-360, 360), None),
                  "duration_ms": (_num(40, 300), 100.0),
                  "shape": (_choice("haversine", "half_sine"), "haversine"),
                  "then": (_choice("stop", "continue"), "stop"),
                  "rest_s": (_num(0, 600), 10.0)},
    "door_slam": {"peak_g": (_num(0.1, 5), 1.0), "side": (_choice("left", "right"), "left"),
                  "hold_s": (_num(0, 600), 3.0)},
    "knock": {"peak_g": (_num(1, 50), 20.0), "axis": (_choice("x", "y", "z", "-x", "-y", "-z"), "x"),
              "hold_s": (_num(0, 600), 1.0)},
    "env": {"env": (_choice(*ENV_NAMES), REQ)},
    "road": {"grade_pct": (_num(-15, 15), 0.0), "bank_deg": (_num(-10, 10), 0.0),
             "transition_s": (_num(0.1, 60), 3.0)},
    "pose": {"down": (_vec3, REQ), "yaw_deg": (_num(-360, 360), 0.0), "rotate_s": (_num(0.5, 60), 3.0),
             "hold_s": (_num(0, 600), 10.0), "max_rate_dps": (_num(5, 400), 60.0)},
}

TOP_KEYS = {"name", "description", "start", "utc_start", "mag_ned_ut", "gnss_ttff_s", "road_roughness",
            "mount_rpy_deg", "segments"}
START_KEYS = {"lat_deg": _num(-85, 85), "lon_deg": _num(-180, 180), "h_m": _num(-500, 9000),
              "heading_deg": _num(-360, 360)}


def validate_segment(seg, path):
    if not isinstance(seg, dict):
        raise ScenarioError(f"{path}: expected an object")
    if "type" not in seg:
        raise ScenarioError(f"{path}.type: missing")
    typ = seg["type"]
    if typ not in SEGMENTS:
        raise ScenarioError(f"{path}.type: unknown segment type {typ!r} (known: {', '.join(SEGMENTS)})")
    spec = SEGMENTS[typ]
    out = {"type": typ}
    for k in seg:
        if k != "type" and k not in spec:
            raise ScenarioError(f"{path}.{k}: unknown key for {typ} (known: {', '.join(spec)})")
    for k, (check, default) in spec.items():
        if k in seg:
            err = check(seg[k])
            if err:
                raise ScenarioError(f"{path}.{k}: {err}")
            out[k] = seg[k]
        elif default is REQ:
            raise ScenarioError(f"{path}.{k}: missing (required for {typ})")
        else:
            out[k] = default
    if typ == "decelerate":
        out["type"] = "accelerate"
    if typ == "cruise":
        if (out["duration_s"] is None) == (out["distance_m"] is None):
            raise ScenarioError(f"{path}: cruise needs exactly one of duration_s, distance_m")
    if typ == "collision":
        if out["angle_deg"] is None:
            out["angle_deg"] = DIRECTIONS[out["direction"]]
        else:
            a = out["angle_deg"] % 360.0
            out["direction"] = min(DIRECTIONS, key=lambda d: min(abs(a - DIRECTIONS[d]),
                                                                 360 - abs(a - DIRECTIONS[d])))
    return out


def validate(doc, where="scenario"):
    """A scenario document (dict) -> normalised dict with validated segments."""
    if not isinstance(doc, dict):
        raise ScenarioError(f"{where}: expected a JSON object at the top level")
    for k in doc:
        if k not in TOP_KEYS:
            raise ScenarioError(f"{k}: unknown top-level key (known: {', '.join(sorted(TOP_KEYS))})")
    start = Start()
    if "start" in doc:
        if not isinstance(doc["start"], dict):
            raise ScenarioError("start: expected an object")
        for k, v in doc["start"].items():
            if k not in START_KEYS:
                raise ScenarioError(f"start.{k}: unknown key (known: {', '.join(START_KEYS)})")
            err = START_KEYS[k](v)
            if err:
                raise ScenarioError(f"start.{k}: {err}")
            setattr(start, k, float(v))
    segs = doc.get("segments")
    if not isinstance(segs, list) or not segs:
        raise ScenarioError("segments: expected a non-empty list")
    out = {"name": str(doc.get("name", "custom")), "description": str(doc.get("description", "")),
           "start": start, "segments": [validate_segment(s, f"segments[{i}]") for i, s in enumerate(segs)]}
    if "utc_start" in doc:
        if not isinstance(doc["utc_start"], str):
            raise ScenarioError("utc_start: expected an ISO-8601 string")
        out["utc_start"] = doc["utc_start"]
    if "mag_ned_ut" in doc:
        err = _vec3(doc["mag_ned_ut"])
        if err:
            raise ScenarioError(f"mag_ned_ut: {err}")
        out["mag_ned_ut"] = [float(c) for c in doc["mag_ned_ut"]]
    if "mount_rpy_deg" in doc:
        v = doc["mount_rpy_deg"]
        if (not isinstance(v, list) or len(v) != 3
                or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in v)):
            raise ScenarioError("mount_rpy_deg: expected a list of 3 numbers (degrees)")
        out["mount_rpy_deg"] = [float(c) for c in v]
    if "road_roughness" in doc:
        err = _num(0, 10)(doc["road_roughness"])
        if err:
            raise ScenarioError(f"road_roughness: {err}")
        out["road_roughness"] = float(doc["road_roughness"])
    if "gnss_ttff_s" in doc:
        err = _num(0, 3600)(doc["gnss_ttff_s"])
        if err:
            raise ScenarioError(f"gnss_ttff_s: {err}")
        out["gnss_ttff_s"] = float(doc["gnss_ttff_s"])
    return out


# --- built-in scenarios ------------------------------------------------------------------------------

class _Plan:
    """Segment list under construction, with a scratch builder that tracks time, speed and
    distance while a procedural scenario is composed."""

    def __init__(self, start=None):
        self.segs = []
        self.b = Builder(start or Start())

    def add(self, typ, **kw):
        seg = validate_segment(dict(type=typ, **kw), f"builtin[{len(self.segs)}]")
        self.segs.append(seg)
        self.b.where = f"builtin[{len(self.segs) - 1}] ({typ})"
        getattr(self.b, "seg_" + seg["type"])(seg)
        return self

    @property
    def t(self):
        return self.b.t

    @property
    def speed_kmh(self):
        return self.b.u / KMH

    def distance_m(self):
        return float(sum(np.sum(c) for c in self.b.chunks["u"]) / 400.0)


def _demo(rng, minutes):
    p = _Plan()
    p.add("env", env="open")
    p.add("stop", duration_s=15)                 # standstill: alignment, first fix at 3 s
    p.add("accelerate", to_kmh=40, accel_mps2=2.0)
    p.add("cruise", duration_s=10)
    p.add("decelerate", to_kmh=25)
    p.add("turn", angle_deg=90, radius_m=20)
    p.add("accelerate", to_kmh=50, accel_mps2=2.0)
    p.add("cruise", duration_s=12)
    p.add("env", env="tunnel")                   # ~70 s without a fix
    p.add("cruise", duration_s=8)
    p.add("decelerate", to_kmh=30, accel_mps2=2.0)
    p.add("cruise", duration_s=4)
    p.add("collision", delta_v_kmh=12, direction="front", duration_ms=100, rest_s=12)
    p.add("accelerate", to_kmh=40, accel_mps2=1.8)
    p.add("cruise", duration_s=8)
    p.add("env", env="open")
    p.add("cruise", duration_s=10)
    p.add("decelerate", to_kmh=25)
    p.add("turn", angle_deg=-90, radius_m=18)
    p.add("accelerate", to_kmh=35)
    p.add("cruise", duration_s=5)
    p.add("stop", duration_s=8)
    return p.segs, "demo: drive, tunnel, 12 km/h frontal collision inside the tunnel, exit (~2.5 min)"


def _street_block(p, rng, v_kmh):
    """Accelerate, cruise a block, maybe something on the way, slow and turn."""
    p.add("accelerate", to_kmh=v_kmh, accel_mps2=float(rng.uniform(1.5, 2.5)))
    p.add("cruise", distance_m=float(rng.uniform(80, 350)))
    r = rng.random()
    if r < 0.12 and v_kmh >= 30:
        p.add("lane_change", offset_m=float(rng.choice([-3.5, 3.5])), duration_s=float(rng.uniform(3, 5)))
        p.add("cruise", distance_m=float(rng.uniform(30, 100)))
    elif r < 0.2:
        p.add("decelerate", to_kmh=15)
        p.add("speed_bump", height_m=float(rng.uniform(0.06, 0.1)))
        p.add("accelerate", to_kmh=v_kmh)
        p.add("cruise", distance_m=float(rng.uniform(30, 100)))
    if rng.random() < 0.35:
        p.add("stop", duration_s=float(rng.uniform(2, 25)))
        p.add("accelerate", to_kmh=18, accel_mps2=1.8)
    else:
        p.add("decelerate", to_kmh=float(rng.uniform(15, 22)))
    p.add("turn", angle_deg=float(rng.choice([-90, 90])) if rng.random() < 0.8
          else float(rng.uniform(-60, 60)) or 30.0, radius_m=float(rng.uniform(9, 20)))


def _collision_at_low_speed(p, rng, tunnel=False):
    u = float(rng.uniform(2.5, 4.5))         # m/s, mean 3.5 (paper 4.3.1)
    p.add("decelerate", to_kmh=u * 3.6) if p.speed_kmh > u * 3.6 else p.add("accelerate", to_kmh=u * 3.6)
    p.add("cruise", duration_s=3)
    d = str(rng.choice(["front", "rear", "left", "right"]))
    dv_max = 20.0 if d != "front" else min(20.0, 1.25 * u * 3.6)
    dv = float(rng.uniform(8.0, max(8.5, dv_max)))
    p.add("collision", delta_v_kmh=round(dv, 1), direction=d,
          duration_ms=float(rng.uniform(80, 150)), shape=str(rng.choice(["haversine", "half_sine"])),
          rest_s=float(rng.uniform(15, 40)))
    p.add("accelerate", to_kmh=18)


def _ideal(rng, minutes):
    total_min = 210.0 if minutes is None else minutes
    total = total_min * 60.0
    n_coll = max(1, int(round(20 * total_min / 210.0)))
    coll_t = [(k + 0.5) / n_coll * total for k in range(n_coll)]
    p = _Plan()
    p.add("env", env="open")
    p.add("stop", duration_s=30)
    k = 0
    while p.t < total:
        if k < n_coll and p.t >= coll_t[k]:
            _collision_at_low_speed(p, rng)
            k += 1
            continue
        _street_block(p, rng, float(rng.uniform(25, 55)))
    while k < n_coll:          # the last one if the time ran out first
        _collision_at_low_speed(p, rng)
        k += 1
    p.add("stop", duration_s=10)
    return p.segs, ("ideal: residential driving below 20 m/s, open sky, 20 low-speed collisions in "
                    "3.5 h (paper 4.3.1; --minutes shortens it, collisions in proportion)")


HARSH_LENGTH_M = 27400.0


def _harsh(rng, minutes):
    # Build the route once to measure it, then again (same random draws) with the open-road
    # stretch on Jean-Talon lengthened so that the whole path is 27.4 km.
    import copy
    probe = _harsh_route(copy.deepcopy(rng), 0.0)
    extra = HARSH_LENGTH_M - probe.distance_m()
    if extra < -900.0:  # three adjusted stretches drawn in 350..550 m: keep at least 50 m of each
        raise ScenarioError(f"harsh: the fixed route is {probe.distance_m():.0f} m, over 27.4 km")
    p = _harsh_route(rng, extra)
    return p.segs, ("harsh: 27.4 km, Old Port urban canyon, highway tunnels and viaducts, open "
                    "road, downtown canyon (paper 4.3.2)")


def _harsh_route(rng, extra_m):
    p = _Plan()
    p.add("env", env="open")
    p.add("stop", duration_s=30)
    # 1. Old Port: severe urban canyon, narrow streets
    p.add("env", env="canyon")
    for i in range(14):
        p.add("accelerate", to_kmh=float(rng.uniform(25, 40)))
        p.add("cruise", distance_m=float(rng.uniform(150, 300)))
        if i % 3 == 0:
            p.add("stop", duration_s=float(rng.uniform(40, 110)))
            p.add("accelerate", to_kmh=18)
        else:
            p.add("decelerate", to_kmh=18)
        p.add("turn", angle_deg=90.0 if i % 2 else -90.0, radius_m=12)
    # 2. highways 134 / 15: tunnels and viaducts
    p.add("env", env="open")
    p.add("accelerate", to_kmh=80, accel_mps2=2.0)
    p.add("cruise", distance_m=1200)
    for tunnel_m, via_m in ((900, 450), (1600, 350), (600, 500)):
        p.add("road", grade_pct=-3.0, transition_s=4)
        p.add("cruise", distance_m=250)
        p.add("road", grade_pct=0.0, transition_s=4)
        p.add("env", env="tunnel")
        p.add("cruise", distance_m=tunnel_m)
        p.add("road", grade_pct=3.0, transition_s=4)
        p.add("cruise", distance_m=250)
        p.add("road", grade_pct=0.0, transition_s=4)
        p.add("env", env="open")
        p.add("cruise", distance_m=900)
        p.add("turn", angle_deg=-45.0 + float(rng.uniform(-5, 5)), radius_m=400)
        p.add("env", env="viaduct")
        p.add("cruise", distance_m=via_m)
        p.add("env", env="open")
        p.add("cruise", distance_m=1100)
    p.add("decelerate", to_kmh=50)
    p.add("turn", angle_deg=-80, radius_m=120)
    # 3. Jean-Talon and Cote-des-Neiges: open sky, traffic lights, a climb
    for i in range(8):
        p.add("accelerate", to_kmh=float(rng.uniform(40, 55)))
        if i == 5:
            p.add("road", grade_pct=5.0, transition_s=5)
        if i == 7:
            p.add("road", grade_pct=0.0, transition_s=5)
        d = float(rng.uniform(350, 550))
        if i in (2, 4, 6):
            d += extra_m / 3.0  # the 27.4 km adjustment, shared; negative when the draws ran long
        p.add("cruise", distance_m=d)
        if i % 2 == 0:
            p.add("stop", duration_s=float(rng.uniform(40, 90)))
        if i in (3, 7):
            p.add("decelerate", to_kmh=20)
            p.add("turn", angle_deg=-90.0 if i == 3 else 90.0, radius_m=15)
    # 4. downtown: severe urban canyon
    p.add("env", env="canyon")
    for i in range(14):
        p.add("accelerate", to_kmh=float(rng.uniform(25, 40)))
        p.add("cruise", distance_m=float(rng.uniform(120, 250)))
        if i % 2 == 0:
            p.add("stop", duration_s=float(rng.uniform(40, 100)))
            p.add("accelerate", to_kmh=18)
        else:
            p.add("decelerate", to_kmh=18)
        p.add("turn", angle_deg=90.0 if i % 3 else -90.0, radius_m=12)
    p.add("accelerate", to_kmh=30)
    p.add("cruise", distance_m=100)
    p.add("stop", duration_s=20)
    return p


CRASH_CASES = [  # delta-V km/h, direction, speed km/h, in tunnel
    (4, "front", 10, False), (8, "rear", 0, False), (12, "left", 20, False),
    (16, "right", 30, False), (20, "front", 35, False), (25, "rear", 20, False),
    (30, "front", 45, False), (6, "right", 15, False), (10, "front", 25, True),
    (18, "left", 30, True), (14, "rear", 0, True), (22, "right", 40, False),
]


def _crash_suite(rng, minutes):
    p = _Plan()
    p.add("env", env="open")
    p.add("stop", duration_s=30)
    for i, (dv, d, v, tun) in enumerate(CRASH_CASES):
        p.add("accelerate", to_kmh=max(v, 30))
        p.add("cruise", duration_s=15)
        if tun and p.b.env[-1][1] != "tunnel":
            p.add("env", env="tunnel")
            p.add("cruise", duration_s=8)
        if v == 0:
            p.add("stop", duration_s=5)
        else:
            p.add("decelerate", to_kmh=v) if v < max(v, 30) else None
            p.add("cruise", duration_s=3)
        p.add("collision", delta_v_kmh=dv, direction=d,
              duration_ms=[80, 100, 120, 150][i % 4], shape="haversine" if i % 2 == 0 else "half_sine",
              rest_s=10)
        nxt_tun = i + 1 < len(CRASH_CASES) and CRASH_CASES[i + 1][3]
        if tun and not nxt_tun:
            p.add("accelerate", to_kmh=30)
            p.add("cruise", duration_s=6)
            p.add("env", env="open")
        if i % 3 == 2:
            p.add("accelerate", to_kmh=25)
            p.add("turn", angle_deg=90.0 if i % 2 else -90.0, radius_m=15)
    p.add("accelerate", to_kmh=30)
    p.add("cruise", duration_s=10)
    p.add("stop", duration_s=10)
    return p.segs, ("crash-suite: 12 collisions of 4-30 km/h, front/rear/left/right, at 0-45 km/h, "
                    "three in a tunnel")


def _nuisance(rng, minutes):
    p = _Plan()
    p.add("env", env="open")
    p.add("stop", duration_s=20)
    p.add("door_slam", peak_g=1.2, side="left")
    p.add("door_slam", peak_g=0.8, side="right")
    p.add("knock", peak_g=20, axis="y")
    for i, (g, v0, v1) in enumerate(((0.8, 50, 0), (0.85, 70, 20), (0.9, 60, 0))):
        p.add("accelerate", to_kmh=v0, accel_mps2=2.5)
        p.add("cruise", duration_s=10)
        p.add("harsh_braking", decel_g=g, to_kmh=v1)
        if v1 == 0:
            p.add("door_slam", peak_g=1.5, side="left" if i else "right")
        p.add("accelerate", to_kmh=30)
        p.add("pothole", depth_m=0.04 + 0.02 * i, peak_g=0.8 + 0.5 * i, side="right" if i % 2 else "left")
        p.add("cruise", duration_s=5)
        p.add("speed_bump", height_m=0.08)
        p.add("cruise", duration_s=5)
        p.add("accelerate", to_kmh=40)
        p.add("turn", angle_deg=90.0 if i % 2 else -90.0, radius_m=25)
        p.add("lane_change", offset_m=3.5 if i % 2 else -3.5, duration_s=3)
        p.add("cruise", duration_s=8)
    p.add("knock", peak_g=30, axis="-z")
    p.add("pothole", depth_m=0.08, peak_g=2.5, side="right")
    p.add("cruise", duration_s=5)
    p.add("stop", duration_s=10)
    p.add("door_slam", peak_g=2.0, side="left", hold_s=5)
    return p.segs, ("nuisance: harsh braking 0.8-0.9 g, potholes, speed bumps, door slams, hard "
                    "cornering, knocks on the unit; no collision")


def cal_orientations():
    """Gravity-down directions in the unit frame: 6 faces, 12 edges, 8 corners (26)."""
    dirs = []
    for ax in range(3):
        for s in (1, -1):
            v = [0, 0, 0]
            v[ax] = s
            dirs.append(v)
    for a, b in ((0, 1), (0, 2), (1, 2)):
        for sa in (1, -1):
            for sb in (1, -1):
                v = [0, 0, 0]
                v[a], v[b] = sa, sb
                dirs.append(v)
    for sx in (1, -1):
        for sy in (1, -1):
            for sz in (1, -1):
                dirs.append([sx, sy, sz])
    return [np.asarray(d, dtype=float) / np.linalg.norm(d) for d in dirs]


def _static_cal(rng, minutes):
    p = _Plan()
    p.add("env", env="indoor")
    p.add("stop", duration_s=1)
    p.add("pose", down=[0, 0, 1], rotate_s=3, hold_s=30)
    todo = cal_orientations()[1:]
    cur = np.array([0.0, 0.0, 1.0])
    while todo:
        # visit the nearest remaining orientation next (keeps the rotations a few tens of deg/s)
        k = int(np.argmax([np.dot(cur, d) for d in todo]))
        d = todo.pop(k)
        p.add("pose", down=[float(c) for c in d], yaw_deg=float(rng.uniform(-20, 20)),
              rotate_s=3, hold_s=10, max_rate_dps=60)
        cur = d
    p.add("pose", down=[0, 0, 1], rotate_s=3, hold_s=10)
    return p.segs, ("static-cal: multi-position static calibration on a table, 26 orientations "
                    "(6 faces, 12 edges, 8 corners), 10 s each, indoor (no fix)")


BUILTIN = {
    "ideal": (_ideal, "residential driving, open sky, 3.5 h, 20 low-speed collisions (paper 4.3.1)"),
    "harsh": (_harsh, "27.4 km: urban canyons, highway tunnels and viaducts, open road (paper 4.3.2)"),
    "static-cal": (_static_cal, "multi-position static calibration, 26 orientations, indoor, no fix"),
    "crash-suite": (_crash_suite, "12 collisions 4-30 km/h front/rear/left/right, some in a tunnel"),
    "nuisance": (_nuisance, "harsh braking, potholes, speed bumps, door slams, cornering, knocks; no collision"),
    "demo": (_demo, "~2.5 min: drive, tunnel, 12 km/h frontal collision inside the tunnel, exit"),
}
PROCEDURAL = {"ideal"}    # --minutes regenerates these; the others are truncated at --minutes


def builtin(name, rng, minutes=None):
    if name not in BUILTIN:
        raise ScenarioError(f"unknown scenario {name!r} (built-in: {', '.join(BUILTIN)}; see --list)")
    fn, _ = BUILTIN[name]
    segs, desc = fn(rng, minutes if name in PROCEDURAL else None)
    return {"name": name, "description": desc, "start": Start(), "segments": segs}
