#!/usr/bin/env python3
"""Generate the shared native-log vectors in tests/vectors/log/ (read by tests/unit/log_test.cpp
and tools/tests/test_log.py).

Every file is assembled from pieces whose nature is known by construction: good frames (with the
values they encode), garbage (bytes that must form no good frame), and a truncated tail. The
expected statistics in expected.json are computed from the pieces, not by running a reader:

  records        good frames (any type, the HEADER included)
  bad_records    maximal runs of consecutive garbage pieces
  skipped_bytes  garbage bytes + the truncated tail
  first_error_offset  offset of the first garbage piece, -1 if none
  truncated      the file ends with a truncated tail

Usage: make_log_vectors.py [OUT_DIR]   (default: tests/vectors/log next to this repo's tools/)
Deterministic: the same code writes the same bytes (a test checks the committed files).
"""
import json
import os
import struct
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ibb import log  # noqa: E402

VECTOR_HEADER = log.Header(
    fw_version="ibb-vectors 1", device_id="bench-07", epoch_hz=200, accel_fs_g=16,
    accel_flags=1, accel_odr_hz=400, gyro_fs_dps=2000, gyro_odr_hz=760, mag_gain_code=3,
    flags=log.HDR_MAG_PRESENT | log.HDR_TEMP_PRESENT | log.HDR_GNSS_PRESENT, mag_odr_dhz=750,
    # binary fractions only, so JSON holds the float32 values exactly
    mount_c_vb=(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    cal_id=0xDEADBEEF,
    cal_accel=(1.0078125, 0.9921875, 1.0, 0.001953125, -0.00390625, 0.0, 0.125, -0.0625, 0.25),
    cal_gyro=(1.0, 1.0, 0.998046875, 0.0, 0.0, 0.0078125, -0.0009765625, 0.00048828125, 0.0),
    cal_mag=(1.5, 0.75, 1.25, 0.0, 0.0, 0.0, 12.5, -30.25, 40.0),
)

# (t_us, accel[3], gyro[3], mag[3], temp, flags, seq): extremes of every field on purpose.
VECTOR_IMU = [
    (1000000, (16, -16, 16368), (1, -2, 3), (120, -340, 560), 200, 0x000F, 0),
    (1005000, (-32768, 32752, 0), (32767, -32768, 0), (-4096, 2047, -2048), -2048, 0x03FF, 1),
    (4294967296 + 5000, (256, 512, -1024), (-1, 0, 1), (0, 0, 0), 2047, 0x0013, 2),
    (4294967296 + 10000, (0, 0, 0), (100, 200, 300), (7, 8, 9), 0, 0x0003, 0xFFFFFFFF),
]

# UART payloads: NMEA with a sync-like A5 5A inside, and a UBX packet start.
VECTOR_UART = [
    (1002000, b"$GPGGA,000000.00,,,,,0,00,99.99,,,,,,*66\r\n\xa5\x5a\x02\x22\x00"),
    (4294967296 + 7000, b"\xb5\x62\x01\x07\x5c\x00" + bytes(range(0, 256, 3))),
]

VECTOR_NOTE = "vectors: make_log_vectors.py, \u00b5-iBB"


class Builder:
    """Concatenates pieces and keeps the expectation by construction."""

    def __init__(self, prologue=None):
        self.data = bytearray(log.prologue() if prologue is None else prologue)
        self.frames = []      # known-type good frames: (offset, type, length)
        self.records = 0
        self.unknown = 0
        self.bad_runs = 0
        self.skipped = 0
        self.first_error = -1
        self.truncated = False
        self._last_garbage = False
        self.header = None
        self.imu, self.uart, self.notes = [], [], []

    def good(self, rtype, payload, value=None):
        off = len(self.data)
        self.data += log.frame(rtype, payload)
        self.records += 1
        self._last_garbage = False
        if 1 <= rtype <= 4:
            self.frames.append((off, rtype, len(payload)))
        else:
            self.unknown += 1
        if rtype == log.REC_HEADER:
            self.header = value
        elif rtype == log.REC_IMU:
            self.imu.append(value)
        elif rtype == log.REC_UART:
            self.uart.append(value)
        elif rtype == log.REC_NOTE:
            self.notes.append(value)

    def garbage(self, b):
        assert b
        if not self._last_garbage:
            self.bad_runs += 1
            if self.first_error < 0:
                self.first_error = len(self.data)
        self._last_garbage = True
        self.skipped += len(b)
        self.data += b

    def tail(self, b):
        """A truncated frame at the end of the file."""
        self.truncated = True
        self.skipped += len(b)
        self.data += b

    # convenience
    def header_rec(self, h=VECTOR_HEADER):
        self.good(log.REC_HEADER, h.encode(), h)

    def imu_rec(self, i):
        r = VECTOR_IMU[i]
        self.good(log.REC_IMU, log.encode_imu(*r), r)

    def uart_rec(self, i):
        t, b = VECTOR_UART[i]
        self.good(log.REC_UART, log.encode_uart(t, b), (t, b))

    def note_rec(self, text=VECTOR_NOTE):
        self.good(log.REC_NOTE, text.encode("utf-8"), text)

    def expected(self, **extra):
        h = self.header
        e = {
            "prologue": {"status": "ok"},
            "stats": {
                "file_size": len(self.data),  # C: stats.bytes = file_size - 12 (fed after the prologue)
                "records": self.records, "bad_records": self.bad_runs,
                "skipped_bytes": self.skipped, "unknown_records": self.unknown,
                "truncated": self.truncated, "first_error_offset": self.first_error,
            },
            "frames": [list(f) for f in self.frames],
            "header": None if h is None else {
                k: (list(v) if isinstance(v, tuple) else v)
                for k, v in vars(h).items() if k != "extra"},
            "imu": [[r[0], *r[1], *r[2], *r[3], r[4], r[5], r[6]] for r in self.imu],
            "uart": [[t, b.hex()] for t, b in self.uart],
            "notes": self.notes,
            "py_error": None,
        }
        e.update(extra)
        return e


def clean_pieces(b, flip_imu=None):
    """The clean log's content; flip_imu=i turns IMU record i into garbage (one byte flipped)."""
    b.header_rec()
    b.note_rec()
    b.imu_rec(0)
    b.uart_rec(0)
    for i in (1, 2):
        if i == flip_imu:
            fr = bytearray(log.frame(log.REC_IMU, log.encode_imu(*VECTOR_IMU[i])))
            fr[len(fr) // 2] ^= 0x10
            b.garbage(bytes(fr))
        else:
            b.imu_rec(i)
    b.uart_rec(1)
    b.imu_rec(3)


def build_all():
    """{file name: (bytes, expectation)}"""
    out = {}

    b = Builder()
    clean_pieces(b)
    out["clean.ibb"] = (bytes(b.data), b.expected())

    b = Builder()
    clean_pieces(b, flip_imu=1)
    out["flipped.ibb"] = (bytes(b.data), b.expected())

    # Garbage between frames: a bad sync, an oversize length, a plausible frame with a bad CRC.
    b = Builder()
    b.header_rec()
    b.imu_rec(0)
    b.garbage(b"\x00\x11\xa5\x33\xa5\x5a\xff\xff\x42")            # bad syncs, oversize length
    b.garbage(b"\xa5\x5a\x02\x22\x00" + bytes(range(7, 7 + 38)))  # IMU-shaped, CRC wrong
    b.imu_rec(1)
    b.uart_rec(0)
    b.garbage(b"\x5a\xa5\xa5")
    b.note_rec()
    b.imu_rec(2)
    out["garbage.ibb"] = (bytes(b.data), b.expected())

    # Truncated in the middle of the last frame.
    b = Builder()
    b.header_rec()
    b.imu_rec(0)
    b.uart_rec(0)
    last = log.frame(log.REC_IMU, log.encode_imu(*VECTOR_IMU[1]))
    b.tail(last[:20])
    out["truncated.ibb"] = (bytes(b.data), b.expected())

    # Ends inside a header-only fragment of a frame (sync and part of the length).
    b = Builder()
    b.header_rec()
    b.imu_rec(0)
    b.tail(b"\xa5\x5a\x02\x22")
    out["truncated_short.ibb"] = (bytes(b.data), b.expected())

    # Near the end, a plausible frame start claiming 4096 bytes, then good frames, then EOF before
    # the claimed end: the claim is a bad frame, the frames after it are good, nothing truncated.
    b = Builder()
    b.header_rec()
    b.imu_rec(0)
    b.garbage(b"\xa5\x5a\x02\x00\x10")
    b.note_rec()
    b.imu_rec(1)
    out["fake_long_frame.ibb"] = (bytes(b.data), b.expected())

    # Trailing garbage with no sync byte at all.
    b = Builder()
    b.header_rec()
    b.imu_rec(0)
    b.garbage(b"\x12\x34\x56")
    out["trailing_garbage.ibb"] = (bytes(b.data), b.expected())

    # Unknown record types with good CRCs: skipped, counted, not corruption.
    b = Builder()
    b.header_rec()
    b.imu_rec(0)
    b.good(0x7F, b"future record type")
    b.good(0x05, b"")
    b.imu_rec(1)
    out["unknown_type.ibb"] = (bytes(b.data), b.expected())

    # A HEADER longer than 196 bytes (a later version appending fields) is accepted.
    b = Builder()
    long_hdr = VECTOR_HEADER.encode() + b"\x01\x02\x03\x04"
    b.good(log.REC_HEADER, long_hdr, VECTOR_HEADER)
    b.imu_rec(0)
    out["long_header.ibb"] = (bytes(b.data), b.expected())

    # The first record is not a HEADER: the frames read, read_log refuses the file.
    b = Builder()
    b.imu_rec(0)
    b.header_rec()
    out["no_header.ibb"] = (bytes(b.data), b.expected(
        py_error={"offset": log.FILE_HDR_LEN, "contains": "missing HEADER"}))

    # Bad magic (text-mode transfer turned CR LF into LF LF) and a version-2 prologue.
    body = Builder()
    body.header_rec()
    body.imu_rec(0)
    frames_only = bytes(body.data[log.FILE_HDR_LEN:])
    out["bad_magic.ibb"] = (b"IBBLOG\n\n" + struct.pack("<HH", 1, 0) + frames_only, {
        "prologue": {"status": "bad_magic", "offset": 0},
        "py_error": {"offset": 0, "contains": "bad magic"}})
    out["version2.ibb"] = (log.prologue(version=2) + frames_only, {
        "prologue": {"status": "unsupported_version", "offset": 8, "version": 2},
        "py_error": {"offset": 8, "contains": "unsupported version 2"}})
    return out


def build_damage(clean, count=24, seed=20261214):
    """Randomly damaged copies of the clean vector (bit flips, inserted and deleted bytes, cuts).
    Their expectations are computed by ibb.log.scan_frames: these files check that the C reader
    agrees with the Python one on damage nobody designed; the vectors above are the independent
    check of both."""
    import random
    rng = random.Random(seed)
    out = {}
    for k in range(count):
        f = bytearray(clean)
        for _ in range(rng.randint(1, 5)):
            pos = rng.randrange(log.FILE_HDR_LEN, len(f))
            op = rng.randrange(5)
            if op == 0:
                f[pos] ^= 1 << rng.randrange(8)
            elif op == 1:
                f[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 6)))
            elif op == 2:
                del f[pos:pos + rng.randint(1, 6)]
            elif op == 3:
                f[pos:pos] = b"\xa5\x5a"  # a false sync
            elif k % 4 == 0:
                del f[pos:]
            if len(f) <= log.FILE_HDR_LEN:
                f = bytearray(clean)
        data = bytes(f)
        st = log.LogStats()
        frames = log.scan_frames(data, log.FILE_HDR_LEN, st)
        out[f"d{k:02d}.ibb"] = (data, {
            "stats": {"file_size": len(data), "records": st.records, "bad_records": st.bad_records,
                      "skipped_bytes": st.skipped_bytes,
                      "unknown_records": sum(1 for fr in frames if not 1 <= fr[1] <= 4),
                      "truncated": st.truncated, "first_error_offset": st.first_error_offset},
            "frames": [[o, t, ln] for o, t, _, ln in frames if 1 <= t <= 4],
        })
    return out


def main(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    out_dir = argv[1] if len(argv) > 1 else os.path.join(here, "..", "..", "tests", "vectors", "log")
    os.makedirs(out_dir, exist_ok=True)
    vectors = build_all()
    expected = {
        "comment": "generated by tools/ibb/make_log_vectors.py; expectations follow from how each "
                   "file was assembled (see that script), not from a reader",
        "vectors": {},
    }
    for name, (data, exp) in vectors.items():
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(data)
        expected["vectors"][name] = exp
    with open(os.path.join(out_dir, "expected.json"), "w", encoding="utf-8") as f:
        json.dump(expected, f, indent=1, ensure_ascii=True)
        f.write("\n")

    dmg_dir = os.path.join(out_dir, "damage")
    os.makedirs(dmg_dir, exist_ok=True)
    damage = {
        "comment": "generated by tools/ibb/make_log_vectors.py: random damage to clean.ibb; the "
                   "expectations are what tools/ibb/log.py reads (a C-against-Python check)",
        "vectors": {},
    }
    for name, (data, exp) in build_damage(vectors["clean.ibb"][0]).items():
        with open(os.path.join(dmg_dir, name), "wb") as f:
            f.write(data)
        damage["vectors"][name] = exp
    with open(os.path.join(dmg_dir, "expected.json"), "w", encoding="utf-8") as f:
        json.dump(damage, f, indent=None, ensure_ascii=True)
        f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
