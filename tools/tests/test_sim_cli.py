"""ibb-sim as a user meets it: good logs replay, bad logs give one line naming the file and offset.

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary.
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
from ibb import log, sensors  # noqa: E402


def sim_path(presets=("host", "host-release")):
    """IBB_SIM, else the first built ibb-sim of the presets in that order (the sanitised host build
    first: the CLI tests are about behaviour; long replays ask for host-release first)."""
    env = os.environ.get("IBB_SIM")
    if env:
        return Path(env)
    for p in (f"build/{name}/host_sim/ibb-sim" for name in presets):
        if (ROOT / p).exists():
            return ROOT / p
    pytest.fail("ibb-sim not built: run cmake --preset host && cmake --build --preset host")


def nmea(body):
    c = 0
    for ch in body:
        c ^= ord(ch)
    return f"${body}*{c:02X}\r\n".encode()


def write_imu_log(path, acc, uart=()):
    """A native log of a vehicle that does not turn: accelerometer specific force acc (N x 3, m/s^2,
    vehicle frame), zero rate, a constant magnetic field, 200 Hz from t = 0, and the UART records
    [(t_us, bytes)] merged in by time."""
    n = acc.shape[0]
    t = np.arange(n, dtype=np.int64) * 5000
    ac, _ = sensors.quantize_accel(acc, 8)
    gy, _ = sensors.quantize_gyro(np.zeros((n, 3)), 500)
    mg, _ = sensors.quantize_mag(np.tile([20.0, -5.0, 45.0], (n, 1)), 1)
    flags = np.full(n, log.IMU_ACCEL_NEW | log.IMU_GYRO_NEW | log.IMU_MAG_NEW | log.IMU_TEMP_VALID, np.uint16)
    with log.LogWriter(str(path), log.Header()) as w:
        w.write_merged(dict(t_us=t, accel=ac, gyro=gy, mag=mg, temp=np.zeros(n, np.int16), flags=flags,
                            seq=np.arange(n)), list(uart))
    return path


def at_rest(seconds):
    """Specific force of a level vehicle at rest, 200 Hz."""
    acc = np.zeros((int(round(seconds * 200)), 3))
    acc[:, 2] = -9.80665
    return acc


def write_drive(path, seconds=20, crash_at_s=10.0, crash_kmh=12.0, fix=True):
    """A level vehicle at rest on a known spot, with one frontal half-sine pulse of crash_kmh."""
    acc = at_rest(seconds)
    dur = 0.1
    amp = crash_kmh / 3.6 * math.pi / (2 * dur)
    i0 = int(crash_at_s * 200)
    for i in range(int(dur * 200)):
        acc[i0 + i, 0] -= amp * math.sin(math.pi * (i + 0.5) / (dur * 200))
    uart = []
    for k in range(seconds):
        q = 1 if fix else 0
        pos = "4529.67600,N,07333.76200,W" if fix else ",,,"
        uart.append((k * 1_000_000 + 20_000,
                     nmea(f"GPRMC,0900{k:02d}.00,{'A' if fix else 'V'},{pos},0.0,0.0,140524,,,A")))
        uart.append((k * 1_000_000 + 40_000,
                     nmea(f"GPGGA,0900{k:02d}.00,{pos},{q},09,0.9,50.0,M,-30.0,M,,")))
    return write_imu_log(path, acc, uart)


def collision_segments(delta_v_kmh, angle_deg, to_kmh=30, cruise_s=5, rest_s=8, duration_ms=100):
    """Scenario segments (docs/scenarios.md): accelerate to to_kmh, cruise, one collision, stop."""
    return [
        {"type": "accelerate", "to_kmh": to_kmh},
        {"type": "cruise", "duration_s": cruise_s},
        {"type": "collision", "delta_v_kmh": delta_v_kmh, "angle_deg": angle_deg, "duration_ms": duration_ms,
         "then": "stop", "rest_s": rest_s},
    ]


def replay_quiet(log_path, out_dir, *extra):
    """ibb-sim replay ... --quiet --no-progress; returns the CompletedProcess."""
    return subprocess.run([str(sim_path()), "replay", str(log_path), "--out", str(out_dir), "--quiet",
                           "--no-progress", *extra], capture_output=True, text=True, timeout=600)


def replay(log_path, out_dir, *extra):
    return subprocess.run([str(sim_path()), "replay", str(log_path), "--out", str(out_dir), "--no-progress", *extra],
                          capture_output=True, text=True, timeout=300)


def test_crash_at_rest_is_detected_where_the_receiver_says(tmp_path):
    lp = write_drive(tmp_path / "d.ibb")
    r = replay(lp, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    events = json.loads((tmp_path / "out" / "events.json").read_text())
    assert len(events) == 1
    e = events[0]
    for key in ("t_s", "lat_deg", "lon_deg", "h_m", "sigma_h_m", "delta_v_kmh", "trigger"):
        assert key in e
    assert e["trigger"] == "delta_v"
    assert 10.0 <= e["t_s"] <= 10.03
    assert e["delta_v_kmh"] == pytest.approx(12.0, rel=0.05)
    assert e["delta_v_lon_kmh"] < -11.0  # frontal
    # 45 deg 29.676' N, 73 deg 33.762' W; h = 50 m MSL - 30 m geoid
    assert e["lat_deg"] == pytest.approx(45 + 29.676 / 60, abs=1e-7)
    assert e["lon_deg"] == pytest.approx(-(73 + 33.762 / 60), abs=1e-7)
    assert e["h_m"] == pytest.approx(20.0, abs=0.01)
    assert e["nav_state"] == "GNSS"
    assert e["utc"].startswith("2024-05-14T09:00:")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["epochs"] == 4000
    assert summary["bad_records"] == 0
    assert summary["events"] == 1
    assert summary["gnss"]["fixes"] >= 18
    track = (tmp_path / "out" / "track.csv").read_text().splitlines()
    assert track[0].startswith("t_s,lat_deg,lon_deg,h_m,")
    assert len(track) == 1 + 200  # 10 Hz for 20 s
    geo = json.loads((tmp_path / "out" / "track.geojson").read_text())
    assert geo["type"] == "FeatureCollection"
    assert [f["geometry"]["type"] for f in geo["features"]] == ["LineString", "Point"]
    assert "replayed" in r.stdout and "collisions detected 1" in r.stdout
    import xml.etree.ElementTree as ET
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    kml = ET.parse(tmp_path / "out" / "track.kml").getroot()
    coords = kml.find(".//k:LineString/k:coordinates", ns).text.split()
    assert len(coords) == 200
    lon, lat, h = map(float, coords[0].split(","))
    assert lat == pytest.approx(45 + 29.676 / 60, abs=1e-7) and lon == pytest.approx(-(73 + 33.762 / 60), abs=1e-7)
    names = [p.find("k:name", ns).text for p in kml.iter("{http://www.opengis.net/kml/2.2}Placemark")]
    assert names == ["track", "collision 1"]


def test_no_gnss_still_replays_and_detects(tmp_path):
    lp = write_drive(tmp_path / "d.ibb", fix=False)
    r = replay(lp, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    events = json.loads((tmp_path / "out" / "events.json").read_text())
    assert len(events) == 1
    assert events[0]["lat_deg"] is None and events[0]["nav_state"] == "NONE"


def test_corruption_is_skipped_and_counted(tmp_path):
    lp = write_drive(tmp_path / "d.ibb")
    data = bytearray(lp.read_bytes())
    bad_at = len(data) // 3
    for k in range(0, 400, 40):  # ten damaged frames around a third of the file
        data[bad_at + k] ^= 0xFF
    lp.write_bytes(bytes(data))
    r = replay(lp, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert 1 <= s["bad_records"] <= 10
    assert s["skipped_bytes"] > 0
    assert abs(s["first_error_offset"] - bad_at) < 60
    assert s["epochs"] >= 4000 - 12
    assert "corrupted record" in r.stderr and str(lp) in r.stderr
    # --strict turns damage into exit status 1
    r2 = replay(lp, tmp_path / "out2", "--strict")
    assert r2.returncode == 1


def test_truncated_log_replays_what_it_has(tmp_path):
    lp = write_drive(tmp_path / "d.ibb")
    data = lp.read_bytes()
    lp.write_bytes(data[: len(data) // 2 + 7])
    r = replay(lp, tmp_path / "out")
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["truncated"] is True
    assert 1900 < s["epochs"] < 2100


@pytest.mark.parametrize("content,needle", [
    (None, "cannot open"),
    (b"", "empty file"),
    (b"IBBLOG", "too short"),
    (b"NOTALOG!\x01\x00\x00\x00" + b"\x00" * 64, "offset 0: bad magic"),
    (b"IBBLOG\r\n\x07\x00\x00\x00" + b"\x00" * 64, "offset 8: unsupported version 7"),
    (b"IBBLOG\r\n\x01\x00\x00\x00" + b"\x00" * 64, "no valid record"),
])
def test_unusable_logs_exit_2_with_one_line(tmp_path, content, needle):
    lp = tmp_path / "bad.ibb"
    if content is not None:
        lp.write_bytes(content)
    r = replay(lp, tmp_path / "out")
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert needle in lines[0] and str(lp) in lines[0]
    out = tmp_path / "out"
    # nothing half-written left looking complete
    if out.exists():
        assert not (out / "track.csv").exists()
        assert not list(out.glob("*.part"))


def test_first_record_must_be_header(tmp_path):
    lp = tmp_path / "nohdr.ibb"
    lp.write_bytes(log.prologue() + log.frame(log.REC_UART, log.encode_uart(0, b"$GPTXT*00\r\n")))
    r = replay(lp, tmp_path / "out")
    assert r.returncode == 2
    assert "first record is not a HEADER" in r.stderr


def test_usage_errors(tmp_path):
    r = subprocess.run([str(sim_path()), "replay", "x.ibb"], capture_output=True, text=True)
    assert r.returncode == 2 and "--out" in r.stderr
    r = subprocess.run([str(sim_path()), "frobnicate"], capture_output=True, text=True)
    assert r.returncode == 2 and "unknown command" in r.stderr
    r = subprocess.run([str(sim_path()), "replay", "x", "--out", str(tmp_path), "--track-hz", "0"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--track-hz" in r.stderr
