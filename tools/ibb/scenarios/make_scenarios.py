#!/usr/bin/env python3
"""Writes the collision bench's scenario files (tools/ibb-scenario --scenario-file):

collision-bench.json  collisions from 8 directions at delta-V 5-40 km/h (5-8 km/h band: 5, 5.5, ...,
                      7.5), pulses 50-150 ms, both shapes, approach speeds 3.5-30 m/s, four of them in
                      tunnels 10 s and 30 s after the entrance (GNSS outage).
nuisance-long.json    ~30 min of what must not trigger: harsh braking 0.8-1.0 g, hard cornering,
                      lane changes, potholes 0.8-2.5 g, speed bumps, door slams 1-2 g at standstill,
                      knocks on the unit 20-30 g on every axis.

Deterministic (no random draws): run it again to regenerate the committed files.
"""
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent

ANGLES = [0, 45, 90, 135, 180, 225, 270, 315]
PULSES = [50, 75, 100, 125, 150]
SPEEDS_MPS = [3.5, 5.0, 8.0, 12.0, 16.0, 20.0, 25.0, 30.0]
LOW_BAND = [5.0, 5.5, 6.0, 6.5, 7.0, 7.5]
HIGH_BAND = [8.0, 9.0, 10.0, 12.0, 15.0, 18.0, 20.0, 25.0, 30.0, 35.0, 40.0]


def collision_bench():
    segs = [{"type": "stop", "duration_s": 30}]
    dvs = []
    for k in range(3):  # three passes over the low band, two over the high band
        dvs += LOW_BAND
        if k < 2:
            dvs += HIGH_BAND
    tunnel_at = {5: 10.0, 15: 30.0, 27: 10.0, 37: 30.0}  # collision index -> seconds inside the tunnel
    for i, dv in enumerate(dvs):
        v = SPEEDS_MPS[i % len(SPEEDS_MPS)]
        ang = ANGLES[(i * 3) % len(ANGLES)]
        # a frontal hit cannot take away more than the speed and some rebound
        if ang in (0, 45, 315) and dv / 3.6 > 1.25 * v:
            ang = 90
        pulse = PULSES[i % len(PULSES)]
        shape = "haversine" if i % 2 == 0 else "half_sine"
        segs.append({"type": "accelerate", "to_kmh": round(v * 3.6, 1), "accel_mps2": 2.0})
        if i in tunnel_at:
            segs.append({"type": "env", "env": "tunnel"})
            segs.append({"type": "cruise", "duration_s": tunnel_at[i]})
        else:
            segs.append({"type": "cruise", "duration_s": 6})
        segs.append({"type": "collision", "delta_v_kmh": dv, "angle_deg": ang, "duration_ms": pulse,
                     "shape": shape, "then": "stop", "rest_s": 6})
        if i in tunnel_at:
            segs.append({"type": "accelerate", "to_kmh": 30})
            segs.append({"type": "cruise", "duration_s": 5})
            segs.append({"type": "env", "env": "open"})
            segs.append({"type": "stop", "duration_s": 8})
        if i % 4 == 3:
            segs.append({"type": "accelerate", "to_kmh": 30})
            segs.append({"type": "turn", "angle_deg": 90 if i % 8 == 3 else -90, "radius_m": 20})
            segs.append({"type": "stop", "duration_s": 3})
    return {"name": "collision-bench",
            "description": "collision bench: %d collisions, delta-V 5-40 km/h from 8 directions, pulses 50-150 ms, "
                           "3.5-30 m/s, 4 in tunnels (10 s / 30 s after the entrance)" % len(dvs),
            "segments": segs}


def nuisance_long():
    segs = [{"type": "stop", "duration_s": 30}]
    axes = ["x", "-x", "y", "-y", "z", "-z"]
    for i in range(12):
        g = 0.80 + 0.02 * (i % 11)  # 0.80 .. 1.00 g
        segs.append({"type": "accelerate", "to_kmh": 40 + 10 * (i % 4)})
        segs.append({"type": "cruise", "duration_s": 8})
        segs.append({"type": "harsh_braking", "decel_g": round(g, 2), "to_kmh": 0 if i % 2 == 0 else 15})
        if i % 2 == 0:
            segs.append({"type": "door_slam", "peak_g": 1.0 + 0.1 * (i % 11), "side": "left" if i % 4 else "right"})
            segs.append({"type": "knock", "peak_g": 20 + 2 * (i % 6), "axis": axes[i % 6], "hold_s": 1})
        segs.append({"type": "accelerate", "to_kmh": 35})
        segs.append({"type": "pothole", "depth_m": 0.04 + 0.01 * (i % 5), "peak_g": round(0.8 + 0.15 * (i % 12), 2),
                     "side": "right" if i % 2 else "left"})
        segs.append({"type": "cruise", "duration_s": 4})
        segs.append({"type": "speed_bump", "height_m": 0.06 + 0.01 * (i % 4), "shock_g": 0.3 + 0.1 * (i % 3)})
        segs.append({"type": "cruise", "duration_s": 4})
        segs.append({"type": "turn", "angle_deg": 90 if i % 2 else -90, "radius_m": 25,
                     "hard_cornering_mps2": 3.9})
        segs.append({"type": "lane_change", "offset_m": 3.5 if i % 2 else -3.5, "duration_s": 2.5})
        segs.append({"type": "accelerate", "to_kmh": 50})
        segs.append({"type": "turn", "angle_deg": -60 if i % 2 else 60, "radius_m": 40})
        segs.append({"type": "pothole", "depth_m": 0.08, "peak_g": 2.5, "side": "left"})
        segs.append({"type": "cruise", "duration_s": 6})
    segs.append({"type": "stop", "duration_s": 10})
    return {"name": "nuisance-long",
            "description": "nuisance set: harsh braking 0.8-1.0 g, potholes 0.8-2.5 g, speed bumps, door slams, "
                           "knocks 20-30 g on every axis, hard cornering, lane changes; no collision",
            "segments": segs}


def main():
    for name, fn in (("collision-bench.json", collision_bench), ("nuisance-long.json", nuisance_long)):
        (HERE / name).write_text(json.dumps(fn(), indent=1) + "\n")
        print("wrote", HERE / name)


if __name__ == "__main__":
    main()
