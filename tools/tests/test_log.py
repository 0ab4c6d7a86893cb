"""tools/ibb/log.py and tools/ibb/sensors.py.

The shared vectors in tests/vectors/log/ are checked here with the same expectations that
tests/unit/log_test.cpp holds the C implementation to. Scale factors are checked against values
worked out by hand from docs/log-format.md; CRCs against a bitwise CRC written from the definition.
"""
import json
import math
import os
import struct
import sys
import time

import numpy as np
import pytest

TOOLS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROOT = os.path.dirname(TOOLS)
sys.path.insert(0, TOOLS)

from ibb import log, sensors  # noqa: E402
from ibb import make_log_vectors  # noqa: E402

VEC_DIR = os.path.join(ROOT, "tests", "vectors", "log")
with open(os.path.join(VEC_DIR, "expected.json"), encoding="utf-8") as _f:
    EXPECTED = json.load(_f)["vectors"]


def crc32_bitwise(data):
    c = 0xFFFFFFFF
    for b in data:
        c ^= b
        for _ in range(8):
            c = (c >> 1) ^ 0xEDB88320 if c & 1 else c >> 1
    return c ^ 0xFFFFFFFF


# ---- shared vectors --------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_vector(name):
    e = EXPECTED[name]
    path = os.path.join(VEC_DIR, name)
    if e["py_error"] is not None:
        with pytest.raises(log.LogError) as ei:
            log.read_log(path)
        msg = str(ei.value)
        assert "\n" not in msg
        assert ei.value.offset == e["py_error"]["offset"]
        assert f"offset {e['py_error']['offset']}:" in msg
        assert e["py_error"]["contains"] in msg
        assert name in msg
        if e["prologue"]["status"] != "ok":
            return
    # The frame scan applies to every readable file (no_header.ibb included).
    with open(path, "rb") as f:
        data = f.read()
    st = log.LogStats(bytes=len(data))
    frames = log.scan_frames(data, log.FILE_HDR_LEN, st)
    x = e["stats"]
    assert st.bytes == x["file_size"]
    assert st.records == x["records"]
    assert st.bad_records == x["bad_records"]
    assert st.skipped_bytes == x["skipped_bytes"]
    assert st.truncated == x["truncated"]
    assert st.first_error_offset == x["first_error_offset"]
    known = [[o, t, ln] for o, t, _, ln in frames if 1 <= t <= 4]
    assert known == e["frames"]
    assert len(frames) - len(known) == x["unknown_records"]
    if e["py_error"] is not None:
        return

    d = log.read_log(path)
    assert d.stats.records == x["records"]
    assert d.stats.bad_records == x["bad_records"]
    assert d.stats.skipped_bytes == x["skipped_bytes"]
    assert d.stats.unknown_records == x["unknown_records"]
    assert d.stats.truncated == x["truncated"]
    assert d.stats.first_error_offset == x["first_error_offset"]
    h = e["header"]
    for k, v in h.items():
        got = getattr(d.header, k)
        assert (list(got) if isinstance(got, tuple) else got) == v, k
    imu = [[int(r["t_us"]), *map(int, r["accel"]), *map(int, r["gyro"]), *map(int, r["mag"]),
            int(r["temp"]), int(r["flags"]), int(r["seq"])] for r in d.imu]
    assert imu == e["imu"]
    assert [[t, b.hex()] for t, b in d.uart] == e["uart"]
    assert d.notes == e["notes"]


def test_vectors_are_what_the_generator_writes(tmp_path):
    make_log_vectors.main(["make_log_vectors.py", str(tmp_path)])

    def files(top):
        return sorted(os.path.relpath(os.path.join(d, f), top) for d, _, fs in os.walk(top) for f in fs)
    names = files(tmp_path)
    assert names == files(VEC_DIR)
    assert "damage/expected.json" in names and "clean.ibb" in names
    for n in names:
        with open(tmp_path / n, "rb") as a, open(os.path.join(VEC_DIR, n), "rb") as b:
            assert a.read() == b.read(), f"{n} is stale: rerun tools/ibb/make_log_vectors.py"


def test_frame_crc_is_the_ieee_definition():
    fr = log.frame(log.REC_NOTE, b"hello, log")
    assert fr[:2] == b"\xa5\x5a"
    assert fr[2] == 4 and struct.unpack("<H", fr[3:5])[0] == 10
    assert struct.unpack("<I", fr[-4:])[0] == crc32_bitwise(fr[2:-4])
    assert crc32_bitwise(b"123456789") == 0xCBF43926  # the standard check value


# ---- writer ---------------------------------------------------------------------------------

def _clean_records():
    """The clean vector's content, for the writer to reproduce."""
    rec = log.imu_array(len(make_log_vectors.VECTOR_IMU))
    for i, (t, a, g, m, tc, fl, sq) in enumerate(make_log_vectors.VECTOR_IMU):
        rec[i] = (t, a, g, m, tc, fl, sq)
    return rec


def _read(p):
    with open(p, "rb") as f:
        return f.read()


def test_writer_reproduces_clean_vector_record_by_record(tmp_path):
    out = tmp_path / "w.ibb"
    V = make_log_vectors
    with log.LogWriter(out, V.VECTOR_HEADER) as w:
        w.note(V.VECTOR_NOTE)
        w.imu(*V.VECTOR_IMU[0])
        w.uart(*V.VECTOR_UART[0])
        w.imu(*V.VECTOR_IMU[1])
        w.imu(*V.VECTOR_IMU[2])
        w.uart(*V.VECTOR_UART[1])
        w.imu(*V.VECTOR_IMU[3])
    assert _read(out) == _read(os.path.join(VEC_DIR, "clean.ibb"))


def test_write_merged_orders_by_time_like_the_clean_vector(tmp_path):
    out = tmp_path / "m.ibb"
    V = make_log_vectors
    with log.LogWriter(out, V.VECTOR_HEADER) as w:
        w.note(V.VECTOR_NOTE)
        w.write_merged(_clean_records(), list(reversed(V.VECTOR_UART)))
    assert _read(out) == _read(os.path.join(VEC_DIR, "clean.ibb"))


def test_uart_at_the_same_time_as_an_epoch_goes_first(tmp_path):
    out = tmp_path / "s.ibb"
    rec = log.make_imu(np.array([0, 5000, 10000]), np.zeros((3, 3), int), np.zeros((3, 3), int))
    with log.LogWriter(out) as w:
        w.write_merged(rec, [(5000, b"A"), (10001, b"B")])
    d = log.read_log(out)
    frames = log.scan_frames(_read(out))
    assert [t for _, t, _, _ in frames] == [1, 2, 3, 2, 2, 3]
    assert d.uart == [(5000, b"A"), (10001, b"B")]
    assert list(d.imu["seq"]) == [0, 1, 2]


def test_imu_block_matches_per_record_writes(tmp_path):
    rng = np.random.default_rng(7)
    n = 500
    t = np.cumsum(rng.integers(0, 10000, n))
    acc = rng.integers(-32768, 32768, (n, 3))
    gyr = rng.integers(-32768, 32768, (n, 3))
    mag = rng.integers(-4096, 2048, (n, 3))
    tmp = rng.integers(-2048, 2048, n)
    fl = rng.integers(0, 1024, n)
    seq = rng.integers(0, 2**32, n)
    a, b = tmp_path / "a.ibb", tmp_path / "b.ibb"
    with log.LogWriter(a) as w:
        w.imu_block(t, acc, gyr, mag, tmp, fl, seq)
    with log.LogWriter(b) as w:
        for i in range(n):
            w.imu(t[i], acc[i], gyr[i], mag[i], tmp[i], fl[i], seq[i])
    assert _read(a) == _read(b)
    d = log.read_log(a)
    assert d.stats.records == n + 1 and d.stats.bad_records == 0
    assert np.array_equal(d.imu["accel"], acc) and np.array_equal(d.imu["seq"], seq)
    assert np.array_equal(d.imu["mag"], mag) and np.array_equal(d.imu["t_us"], t)


def test_default_flags_and_sequence(tmp_path):
    out = tmp_path / "f.ibb"
    z = np.zeros((2, 3), int)
    with log.LogWriter(out) as w:
        w.imu_block(np.array([0, 5000]), z, z)             # no mag, no temp given
        w.imu_block(np.array([10000]), z[:1], z[:1], z[:1], np.zeros(1, int))
        w.imu(15000, (0, 0, 0), (0, 0, 0))
    d = log.read_log(out)
    assert list(d.imu["seq"]) == [0, 1, 2, 3]
    assert list(d.imu["flags"]) == [0x3, 0x3, 0xF, 0xF]


def test_uart_is_split_at_4088_bytes(tmp_path):
    out = tmp_path / "u.ibb"
    data = bytes(i % 251 for i in range(10000))
    with log.LogWriter(out) as w:
        w.uart(123, data)
    d = log.read_log(out)
    assert [len(b) for _, b in d.uart] == [4088, 4088, 1824]
    assert all(t == 123 for t, _ in d.uart)
    assert d.uart_bytes() == data


def test_part_file_until_close_and_removed_on_error(tmp_path):
    out = tmp_path / "p.ibb"
    w = log.LogWriter(out)
    w.note("x")
    assert not out.exists() and (tmp_path / "p.ibb.part").exists()
    w.close()
    assert out.exists() and not (tmp_path / "p.ibb.part").exists()

    out2 = tmp_path / "q.ibb"
    with pytest.raises(RuntimeError):
        with log.LogWriter(out2) as w:
            w.note("y")
            raise RuntimeError("generator failed")
    assert not out2.exists() and not (tmp_path / "q.ibb.part").exists()


def test_writer_rejects_bad_input(tmp_path):
    with log.LogWriter(tmp_path / "r.ibb") as w:
        w.imu(10, (0, 0, 0), (0, 0, 0))
        with pytest.raises(ValueError, match="back in time"):
            w.imu(9, (0, 0, 0), (0, 0, 0))
        with pytest.raises(ValueError, match="back in time"):
            w.uart(5, b"x")
        with pytest.raises(ValueError, match="index 2"):
            w.imu_block(np.array([20, 30, 25]), np.zeros((3, 3), int), np.zeros((3, 3), int))
        with pytest.raises(TypeError, match="integers"):
            w.imu_block(np.array([40]), np.zeros((1, 3)), np.zeros((1, 3), int))
        with pytest.raises(ValueError, match="out of range"):
            w.imu_block(np.array([40]), np.full((1, 3), 40000), np.zeros((1, 3), int))
        with pytest.raises(ValueError):
            w.imu(50, (40000, 0, 0), (0, 0, 0))
        with pytest.raises(ValueError, match="max 4096"):
            w.note("n" * 4097)
    with pytest.raises(ValueError, match="longer than 15"):
        log.Header(fw_version="x" * 16).encode()


def test_time_reversal_allowed_is_counted(tmp_path):
    out = tmp_path / "t.ibb"
    with log.LogWriter(out, allow_time_reversal=True) as w:
        w.imu(100, (0, 0, 0), (0, 0, 0))
        w.imu(50, (0, 0, 0), (0, 0, 0))
        w.uart(40, b"x")
    assert log.read_log(out).stats.time_reversals == 2


def test_header_round_trip_and_defaults():
    h = log.Header()
    p = h.encode()
    assert len(p) == 196
    assert log.Header.decode(p) == h
    assert (h.epoch_hz, h.accel_fs_g, h.accel_hr, h.accel_odr_hz) == (200, 8, True, 400)
    assert (h.gyro_fs_dps, h.gyro_odr_hz, h.mag_gain_code, h.mag_odr_dhz, h.flags) == (500, 380, 1, 2200, 7)
    # the byte layout of docs/log-format.md, field by field
    assert p[:16] == b"ibb-tools 0.1\0\0\0"
    assert struct.unpack_from("<HBBHHHBBHH", p, 32) == (200, 8, 1, 400, 500, 380, 1, 7, 2200, 0)
    assert struct.unpack_from("<9f", p, 48) == (1, 0, 0, 0, 1, 0, 0, 0, 1)
    assert struct.unpack_from("<I", p, 84) == (0,)
    assert struct.unpack_from("<9f", p, 88) == (1, 1, 1, 0, 0, 0, 0, 0, 0)
    with pytest.raises(ValueError):
        log.Header.decode(p[:195])


def test_imu_payload_layout():
    p = log.encode_imu(0x0102030405060708, (1, -1, 2), (3, -3, 4), (-4096, 5, 6), -7, 0x3FF, 0xA1B2C3D4)
    assert len(p) == 34
    assert p[:8] == bytes([8, 7, 6, 5, 4, 3, 2, 1])
    assert p[8:10] == b"\x01\x00" and p[10:12] == b"\xff\xff"
    assert p[20:22] == b"\x00\xf0"  # -4096
    assert p[26:28] == b"\xf9\xff" and p[28:30] == b"\xff\x03" and p[30:34] == b"\xd4\xc3\xb2\xa1"


def test_random_damage_accounts_for_every_byte():
    clean = _read(os.path.join(VEC_DIR, "clean.ibb"))
    rng = np.random.default_rng(3)
    for _ in range(300):
        f = bytearray(clean)
        for _ in range(int(rng.integers(1, 5))):
            pos = int(rng.integers(12, len(f)))
            k = int(rng.integers(0, 4))
            if k == 0:
                f[pos] ^= 1 << int(rng.integers(0, 8))
            elif k == 1:
                f.insert(pos, int(rng.integers(0, 256)))
            elif k == 2:
                del f[pos]
            else:
                del f[pos:]
            if len(f) <= 12:
                f = bytearray(clean)
        st = log.LogStats()
        frames = log.scan_frames(bytes(f), 12, st)
        framed = sum(ln + 9 for _, _, _, ln in frames)
        assert framed + st.skipped_bytes == len(f) - 12
        assert (st.bad_records == 0) == (st.first_error_offset == -1)


def test_read_errors_name_file_and_offset(tmp_path):
    p = tmp_path / "short.ibb"
    p.write_bytes(b"IBB")
    with pytest.raises(log.LogError, match=r"short.ibb: offset 0: bad magic"):
        log.read_log(p)
    p.write_bytes(b"IBBLOG\r\n\x01")
    with pytest.raises(log.LogError, match=r"offset 8: file ends inside the prologue"):
        log.read_log(p)
    p.write_bytes(log.prologue())
    with pytest.raises(log.LogError, match=r"offset 12: missing HEADER"):
        log.read_log(p)
    p.write_bytes(log.prologue() + log.frame(log.REC_HEADER, bytes(100)))
    with pytest.raises(log.LogError, match=r"offset 12: HEADER payload is 100 bytes"):
        log.read_log(p)


def test_imu_block_throughput(tmp_path):
    """The scenario generator writes millions of epochs: the bulk path must stay fast.
    Measured on the development machine: about 1.2 M records/s; the bound is far below that."""
    n = 200_000
    z = np.zeros((n, 3), np.int16)
    t = np.arange(n, dtype=np.int64) * 5000
    t0 = time.perf_counter()
    with log.LogWriter(tmp_path / "big.ibb") as w:
        w.imu_block(t, z, z, z, np.zeros(n, np.int16))
    rate = n / (time.perf_counter() - t0)
    assert rate > 300_000, f"imu_block wrote {rate:.0f} records/s"


# ---- sensors ----------------------------------------------------------------------------------

def test_scale_factors_by_hand():
    # 4 mg per 12-bit LSB at 8 g -> 0.25 mg per count of the left-justified value
    assert sensors.accel_mps2_per_count(8) == pytest.approx(0.25e-3 * 9.80665, rel=1e-12)
    assert sensors.accel_mps2_per_count(16) == pytest.approx(0.75e-3 * 9.80665, rel=1e-12)
    assert sensors.gyro_rads_per_count(500) == pytest.approx(0.0175 * math.pi / 180, rel=1e-12)
    assert sensors.gyro_rads_per_count(2000) == pytest.approx(0.070 * math.pi / 180, rel=1e-12)
    x, y, z = sensors.mag_ut_per_count(1)
    assert (x, y, z) == pytest.approx((100 / 1100, 100 / 1100, 100 / 980))
    with pytest.raises(ValueError, match="supported"):
        sensors.accel_mps2_per_count(3)
    with pytest.raises(ValueError):
        sensors.mag_ut_per_count(0)


def test_quantize_accel():
    c, clip = sensors.quantize_accel(np.array([9.80665, -9.80665, 0.0]), 8)
    assert list(c) == [250 * 16, -250 * 16, 0] and not clip.any()   # 1 g = 1000 mg / 4 mg
    c, clip = sensors.quantize_accel(np.array([20 * 9.80665, -20 * 9.80665, 8.18 * 9.80665]), 8)
    assert list(c) == [2047 * 16, -2048 * 16, 2045 * 16]
    assert list(clip) == [True, True, False]
    c, _ = sensors.quantize_accel(np.array([9.80665]), 8, hr=False)  # 10-bit: 16 mg steps
    assert list(c) == [round(1000 / 16) * 64]
    assert c.dtype == np.int16


def test_quantize_gyro_mag_temp():
    c, clip = sensors.quantize_gyro(np.array([1.0, -100.0]), 500)
    assert c[0] == round(math.degrees(1.0) / 0.0175)
    assert c[1] == -32768 and clip[1] and not clip[0]
    c, clip = sensors.quantize_mag(np.array([[50.0, -20.0, 50.0], [200.0, 0.0, 0.0]]), 1)
    assert c[0].tolist() == [550, -220, 490]
    assert c[1].tolist() == [-4096, 0, 0] and clip[1].tolist() == [True, False, False]
    ut = sensors.mag_counts_to_ut(c, 1)
    assert np.isnan(ut[1, 0]) and ut[0, 2] == pytest.approx(50.0)
    c, clip = sensors.quantize_temp(np.array([25.3, -300.0]))
    assert c.tolist() == [202, -2048] and clip.tolist() == [False, True]
    with pytest.raises(ValueError, match="non-finite"):
        sensors.quantize_gyro(np.array([np.nan]), 500)


def test_quantize_round_trip_within_half_lsb():
    rng = np.random.default_rng(11)
    for fs in sensors.ACCEL_FS_G:
        lsb = sensors.accel_mps2_per_count(fs) * 16
        x = rng.uniform(-fs * 9.8, fs * 9.8, (1000, 3)) * 0.99
        c, clip = sensors.quantize_accel(x, fs)
        err = sensors.accel_counts_to_mps2(c, fs) - x
        assert np.all(np.abs(err[~clip]) <= lsb / 2 + 1e-12)
    for fs in sensors.GYRO_FS_DPS:
        lsb = sensors.gyro_rads_per_count(fs)
        x = rng.uniform(-1, 1, (1000, 3)) * math.radians(fs) * 0.99
        c, clip = sensors.quantize_gyro(x, fs)
        assert not clip.any()
        assert np.all(np.abs(sensors.gyro_counts_to_rads(c, fs) - x) <= lsb / 2 + 1e-12)


def test_clip_flags():
    a = np.array([[False, True, False], [False, False, False]])
    g = np.array([[False, False, False], [True, False, False]])
    f = log.clip_flags(a, g, None)
    assert f.tolist() == [log.IMU_ACCEL_CLIP, log.IMU_GYRO_CLIP]


def test_counts_to_si_uses_header_ranges():
    h = log.Header(accel_fs_g=16, gyro_fs_dps=2000, mag_gain_code=1)
    rec = log.imu_array(1)
    rec["accel"] = (16, 0, -16)
    rec["gyro"] = (1, 0, 0)
    rec["mag"] = (1100, 0, -4096)
    rec["temp"] = 16
    si = sensors.counts_to_si(rec, h)
    assert si["accel"][0, 0] == pytest.approx(12e-3 * 9.80665)
    assert si["gyro"][0, 0] == pytest.approx(math.radians(0.070))
    assert si["mag"][0, 0] == pytest.approx(100.0) and np.isnan(si["mag"][0, 2])
    assert si["temp"][0] == 2.0
