"""The soak run shortened to 1 h (tools/ibb/bench_soak.py; the 24 h run is `./tools/bench soak`) and
the log concatenation under it (tools/ibb/logcat.py)."""
import math
import sys

import numpy as np
import pytest

from test_sim_cli import ROOT, sim_path, write_drive

sys.path.insert(0, str(ROOT / "tools"))
from ibb import bench_soak, logcat, logmutate  # noqa: E402
from ibb import log as ibblog  # noqa: E402


def rmc_times(lg):
    out = []
    for t, b in lg.uart:
        if b.startswith(b"$GPRMC"):
            f = b.split(b",")
            out.append((t, f[1].decode(), f[9].decode()))
    return out


def test_logcat_clock_sequence_and_utc_run_on(tmp_path):
    a = write_drive(tmp_path / "a.ibb", seconds=6, crash_at_s=3.0)
    b = write_drive(tmp_path / "b.ibb", seconds=6, crash_at_s=3.0)
    out = tmp_path / "ab.ibb"
    fig = logcat.concat(str(out), [str(a), str(b)])
    lg = ibblog.read_log(out)
    t = lg.imu["t_us"].astype(np.int64)
    assert lg.imu.shape[0] == 2400 == fig["epochs"]
    assert set(np.diff(t)) == {5000} and set(np.diff(lg.imu["seq"].astype(np.int64))) == {1}
    assert fig["offsets_s"] == [0.0, 6.0]
    # UART of the second log moved by 6 s with its UTC: RMC at log time 6.02 s says 09:00:06
    rm = rmc_times(lg)
    assert rm[6][0] == 6_020_000 and rm[6][1] == "090006.00" and rm[6][2] == "140524"
    for _, body in lg.uart:  # every rewritten sentence still checks
        core, ck = body[1:-2].split(b"*")
        assert int(ck, 16) == logmutate.checksum(core)


def test_logcat_refuses_a_different_device_and_cleans_up(tmp_path):
    a = write_drive(tmp_path / "a.ibb", seconds=6, crash_at_s=3.0)
    lg = ibblog.read_log(a)
    h = lg.header
    h.gyro_fs_dps = 2000
    other = tmp_path / "o.ibb"
    ibblog.write_log(other, h, lg.imu, lg.uart)
    with pytest.raises(logcat.CatError, match="gyro_fs_dps"):
        logcat.concat(str(tmp_path / "x.ibb"), [str(a), str(other)])
    assert not (tmp_path / "x.ibb").exists() and not (tmp_path / "x.ibb.part").exists()


def test_pose_rotation_keeps_distances_and_turns_headings():
    p = logcat.Pose(start=(45.0, -73.0), anchor=(45.1, -73.2), rot_deg=90.0)
    assert p.apply(45.0, -73.0) == pytest.approx((45.1, -73.2))
    # 1 km north of the start goes 1 km east of the anchor after a +90 deg turn
    lat, lon = p.apply(45.0 + math.degrees(1000.0 / logmutate.EARTH_R_M), -73.0)
    from ibb import eval as ibbeval
    e, n = ibbeval.enu_offset(lat, lon, 45.1, -73.2)
    assert e == pytest.approx(1000.0, rel=5e-3) and abs(n) < 5.0
    assert p.course(300.0) == pytest.approx(30.0)


def test_one_hour_soak(tmp_path):
    f = bench_soak.run_soak(1.0, 15.0, 1, tmp_path, sim_path(), per_chunk=False)  # the bench also compares chunks alone
    assert f["hours"] >= 1.0
    failed = [k for k, ok in f["checks"].items() if not ok]
    assert not failed, f"{failed}: {f}"
    assert f["truth_collisions"] >= 3     # 20 per 210 min in proportion: the check is not vacuous
