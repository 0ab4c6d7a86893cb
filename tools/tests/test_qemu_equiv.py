"""The cross-compiled firmware on a Cortex-M4F (QEMU mps2-an386) computes what ibb-sim computes on x86.

Both runs link the same firmware, drivers, host register models, replay semantics and output writers
(hal/qemu_m4/main.c); only the platform differs (newlib's libm and printf, semihosting I/O). So the
same log must give the same events at the same epochs, the same navigation states row by row, and
positions within 1 cm of each other.

Builds the qemu-m4 preset itself (incremental). Skips only when qemu-system-arm or arm-none-eabi-gcc
is missing (./tools/setup installs both). IBB_QEMU_ELF overrides the image, IBB_SIM the host binary.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from ibb import bench_perf, log, sensors  # noqa: E402
from test_sim_cli import nmea, replay, write_drive  # noqa: E402

pytestmark = pytest.mark.skipif(
    bool(bench_perf.missing_tools()),
    reason=f"{', '.join(bench_perf.missing_tools())} not installed (./tools/setup installs qemu-system-arm and "
           "gcc-arm-none-eabi)")


@pytest.fixture(scope="module")
def qemu_elf():
    env = os.environ.get("IBB_QEMU_ELF")
    if env:
        return Path(env)
    r = subprocess.run(["cmake", "--preset", "qemu-m4"], cwd=ROOT, capture_output=True, text=True) \
        if not (ROOT / "build" / "qemu-m4" / "build.ninja").exists() else None
    assert r is None or r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(["cmake", "--build", "--preset", "qemu-m4", "-j", "2"], cwd=ROOT, capture_output=True,
                       text=True)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    return bench_perf.QEMU_ELF


def write_moving_drive(path, seconds=40, crash_at_s=30.0, crash_kmh=15.0):
    """Accelerate north-east to ~10 m/s, turn left at a steady yaw rate, then one frontal pulse.
    GNSS at 1 Hz follows the same kinematics (RMC + GGA), so navigation has work to do."""
    hz = 200
    n = seconds * hz
    dt = 1.0 / hz
    t = np.arange(n) * dt
    yaw = np.zeros(n)
    speed = np.zeros(n)
    acc_lon = np.where(t < 8.0, 1.25, 0.0)
    yaw_rate = np.where((t > 12.0) & (t < 22.0), math.radians(9.0), 0.0)
    for i in range(1, n):
        speed[i] = speed[i - 1] + acc_lon[i - 1] * dt
        yaw[i] = yaw[i - 1] + yaw_rate[i - 1] * dt
    yaw += math.radians(45.0)
    i0 = int(crash_at_s * hz)
    dur = 0.1
    amp = crash_kmh / 3.6 * math.pi / (2 * dur)
    pulse = np.zeros(n)
    for k in range(int(dur * hz)):
        pulse[i0 + k] = -amp * math.sin(math.pi * (k + 0.5) / (dur * hz))
    for i in range(i0, n):
        speed[i] = max(0.0, speed[i - 1] + pulse[i - 1] * dt) if i > i0 else speed[i]
    acc = np.zeros((n, 3))
    acc[:, 0] = acc_lon + pulse                     # body x forward
    acc[:, 1] = speed * yaw_rate                    # centripetal, body y right (turning right is +)
    acc[:, 2] = -9.80665                            # z down: specific force of a level vehicle
    gyr = np.zeros((n, 3))
    gyr[:, 2] = yaw_rate
    ac, _ = sensors.quantize_accel(acc, 8)
    gy, _ = sensors.quantize_gyro(gyr, 500)
    mg, _ = sensors.quantize_mag(np.tile([20.0, -5.0, 45.0], (n, 1)), 1)
    flags = np.full(n, log.IMU_ACCEL_NEW | log.IMU_GYRO_NEW | log.IMU_MAG_NEW | log.IMU_TEMP_VALID, np.uint16)
    # positions from the kinematics (flat earth around 45.5 N, 73.6 W)
    north = np.cumsum(speed * np.cos(yaw)) * dt
    east = np.cumsum(speed * np.sin(yaw)) * dt
    lat0, lon0 = 45.4946, -73.5627
    uart = []
    for k in range(seconds):
        i = k * hz
        lat = lat0 + math.degrees(north[i] / 6378137.0)
        lon = lon0 + math.degrees(east[i] / (6378137.0 * math.cos(math.radians(lat0))))
        la = f"{int(abs(lat)):02d}{(abs(lat) % 1) * 60:08.5f},N"
        lo = f"{int(abs(lon)):03d}{(abs(lon) % 1) * 60:08.5f},W"
        kn = speed[i] * 3600 / 1852
        cog = (math.degrees(yaw[i]) + 360) % 360
        uart.append((k * 1_000_000 + 20_000, nmea(f"GPRMC,0900{k:02d}.00,A,{la},{lo},{kn:.2f},{cog:.1f},140524,,,A")))
        uart.append((k * 1_000_000 + 40_000, nmea(f"GPGGA,0900{k:02d}.00,{la},{lo},1,09,0.9,50.0,M,-30.0,M,,")))
    with log.LogWriter(str(path), log.Header()) as w:
        w.write_merged(dict(t_us=(t * 1e6).astype(np.int64), accel=ac, gyro=gy, mag=mg,
                            temp=np.zeros(n, np.int16), flags=flags, seq=np.arange(n)), uart)
    return path


def both_ways(lp, tmp_path, elf):
    host, arm = tmp_path / "host", tmp_path / "arm"
    r = replay(lp, host, "--quiet")
    assert r.returncode == 0, r.stderr
    s_arm = bench_perf.run_qemu(lp, arm, elf, timeout=600)
    return host, arm, s_arm


def check_equivalent(host, arm, min_rows_with_position, want_events):
    c = bench_perf.compare_outputs(host, arm)
    assert c["track_rows"][0] == c["track_rows"][1] and c["track_rows"][0] > 0, c
    assert c["time_mismatches"] == 0, c
    assert c["state_mismatches"] == 0, c
    assert c["rows_with_position"] >= min_rows_with_position, c
    assert c["max_pos_diff_m"] < 0.01, c
    assert c["events"] == [want_events, want_events], c
    assert c["event_mismatches"] == 0, c
    assert c["event_max_pos_diff_m"] < 0.01, c
    assert c["event_max_delta_v_diff_kmh"] < 0.05, c
    return c


def test_crash_at_rest_same_on_arm_and_host(tmp_path, qemu_elf):
    lp = write_drive(tmp_path / "d.ibb", seconds=20)
    host, arm, s = both_ways(lp, tmp_path, qemu_elf)
    assert s["epochs"] == 4000 and s["bad_records"] == 0
    check_equivalent(host, arm, min_rows_with_position=190, want_events=1)
    ev = json.loads((arm / "events.json").read_text())[0]
    assert ev["delta_v_kmh"] == pytest.approx(12.0, rel=0.05)  # the ARM run found the pulse itself
    assert ev["utc"].startswith("2024-05-14T09:00:")            # 64-bit printf on newlib (not nano)
    # the measurement hooks ran: every epoch between markers, stack measured inside the budget window
    assert s["epoch_kinds"]["imu"] + s["epoch_kinds"]["gnss"] + s["epoch_kinds"]["flash"] == 4000
    assert s["epoch_kinds"]["gnss"] >= 18
    assert 0 < s["stack"]["epoch_peak_bytes"] < s["stack"]["window_bytes"] and not s["stack"]["window_exceeded"]


def test_moving_drive_with_turn_and_crash_same_on_arm_and_host(tmp_path, qemu_elf):
    lp = write_moving_drive(tmp_path / "m.ibb")
    host, arm, s = both_ways(lp, tmp_path, qemu_elf)
    assert s["epochs"] == 8000
    c = check_equivalent(host, arm, min_rows_with_position=390, want_events=1)
    # the vehicle moved, so the comparison covers changing positions, not one repeated point
    rows = [r for r in bench_perf.read_track(arm / "track.csv") if r["lat_deg"]]
    span = bench_perf._pos_diff_m(rows[0], rows[-1])
    assert span > 100.0, span
    assert c["max_speed_diff_mps"] < 0.01


def test_comparison_sees_a_moved_position(tmp_path, qemu_elf):
    """The check itself: a track moved by 2 cm in one row, or an event one epoch late, is caught."""
    lp = write_drive(tmp_path / "d.ibb", seconds=12, crash_at_s=6.0)
    host, arm, _ = both_ways(lp, tmp_path, qemu_elf)
    lines = (arm / "track.csv").read_text().splitlines()
    cols = lines[50].split(",")
    cols[1] = f"{float(cols[1]) + 0.02 / 111_000:.9f}"
    lines[50] = ",".join(cols)
    (arm / "track.csv").write_text("\n".join(lines) + "\n")
    c = bench_perf.compare_outputs(host, arm)
    assert 0.015 < c["max_pos_diff_m"] < 0.025
    ev = json.loads((arm / "events.json").read_text())
    ev[0]["t_s"] = round(ev[0]["t_s"] + 0.005, 3)
    (arm / "events.json").write_text(json.dumps(ev))
    assert bench_perf.compare_outputs(host, arm)["event_mismatches"] == 1


def test_bad_log_is_one_line_and_status_2(tmp_path, qemu_elf):
    bad = tmp_path / "bad.ibb"
    bad.write_bytes(b"not a log at all")
    with pytest.raises(bench_perf.BenchError) as ei:
        bench_perf.run_qemu(bad, tmp_path / "out", qemu_elf, timeout=60)
    assert "exited 2" in str(ei.value) and "not a native .ibb log" in str(ei.value)

