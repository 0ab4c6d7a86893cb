"""The collision bench's latency reference (tools/ibb/bench_collision.py): the time the true
horizontal delta-V of a pulse crosses a threshold, against the haversine pulse's closed form."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ibb import bench_collision as bc  # noqa: E402


def haversine_truth(dv_kmh, dur_s, heading_deg, v0=(8.0, -3.0), t_start=10.0, rate=200.0):
    """Truth rows at `rate` Hz: constant velocity v0 (north, east), then a haversine pulse of dv_kmh
    against heading_deg (the change points along -heading)."""
    t = np.arange(0.0, 20.0, 1.0 / rate)
    tau = np.clip((t - t_start) / dur_s, 0.0, 1.0)
    frac = tau - np.sin(2 * math.pi * tau) / (2 * math.pi)  # cumulative fraction of delta-V
    dv = dv_kmh / 3.6 * frac
    h = math.radians(heading_deg)
    return {"t_s": t, "vn_mps": v0[0] - dv * math.cos(h), "ve_mps": v0[1] - dv * math.sin(h)}


def analytic_crossing(dv_kmh, dur_s, thr_kmh):
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        if dv_kmh * (mid - math.sin(2 * math.pi * mid) / (2 * math.pi)) < thr_kmh:
            lo = mid
        else:
            hi = mid
    return lo * dur_s


@pytest.mark.parametrize("dv, dur, thr, heading", [(12.0, 0.1, 4.5, 30.0), (6.0, 0.15, 4.5, 200.0),
                                                   (30.0, 0.05, 8.0, 90.0)])
def test_crossing_time_matches_the_closed_form(dv, dur, thr, heading):
    tr = haversine_truth(dv, dur, heading)
    tc = bc._crossing_time(tr, 10.0, dur, thr)
    # linear interpolation between 5 ms rows of a smooth curve: well under a millisecond
    assert tc == pytest.approx(10.0 + analytic_crossing(dv, dur, thr), abs=3e-4)


def test_no_crossing_below_the_threshold():
    tr = haversine_truth(4.0, 0.1, 0.0)
    assert bc._crossing_time(tr, 10.0, 0.1, 4.5) is None
