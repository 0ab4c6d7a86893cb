"""tools/ibb-verify on the record chain the firmware writes: a generated drive with three collisions
replayed by ibb-sim with a device key (--key-file) into a store dump (--store-dump). The chain is
recomputed here with Python's hmac/hashlib (independent of the firmware's SHA-256); then the dump is
tampered with (one byte, with and without fixing the CRC; two records swapped; one removed) and
each change must be reported, with exit status 1; the intact dump passes with 0.

Needs the host build (./tools/test builds it first); IBB_SIM overrides the binary.
"""
import hashlib
import hmac
import importlib.machinery
import importlib.util
import struct
import subprocess
import sys
import zlib

import pytest

from test_sim_cli import ROOT, collision_segments, replay_quiet  # noqa: E402  (shared helpers)

VERIFY = ROOT / "tools" / "ibb-verify"
_loader = importlib.machinery.SourceFileLoader("ibb_verify", str(VERIFY))
_spec = importlib.util.spec_from_loader("ibb_verify", _loader)
ibb_verify = importlib.util.module_from_spec(_spec)
_loader.exec_module(ibb_verify)

KEY_HEX = "000102030405060708090a0b0c0d0e0f" "f0e1d2c3b4a5968778695a4b3c2d1e0f"
SCENARIO = {
    "name": "verify-test",
    "segments": [
        {"type": "stop", "duration_s": 12},
        *collision_segments(12, 0),
        *collision_segments(14, 180),
        *collision_segments(16, 90),
    ],
}


@pytest.fixture(scope="module")
def dump(scenario_log):
    log = scenario_log(SCENARIO, seed=5)
    d = log.parent
    key = d / "key.hex"
    key.write_text(KEY_HEX + "\n")
    dmp = d / "store.bin"
    r = replay_quiet(log, d / "out", "--key-file", str(key), "--store-dump", str(dmp))
    assert r.returncode == 0, r.stderr
    return key, dmp.read_bytes()


def run_verify(key, img, tmp_path, *extra):
    p = tmp_path / "d.bin"
    p.write_bytes(img)
    r = subprocess.run([sys.executable, str(VERIFY), "--key-file", str(key), str(p), *extra], capture_output=True,
                       text=True)
    return r.returncode, r.stdout, r.stderr


def committed(img):
    entries, _ = ibb_verify.parse_journal(img, 2048)
    return [e for e in entries if e["committed"] and e["crc_ok"]]


def entry_bytes(img, e):
    n = ibb_verify.HDR + ibb_verify.pad4(len(e["payload"])) + ibb_verify.TRL
    return img[e["off"]:e["off"] + n]


def test_firmware_tags_match_python_hmac(dump):
    key, img = dump
    recs = committed(img)
    assert len(recs) >= 3, "the drive should leave three records"
    prev = bytes(32)
    k = bytes.fromhex(KEY_HEX)
    for e in recs:
        p = e["payload"]
        assert p[0] == 4, "a keyed device writes format 4 records (format 3 + tag)"
        want = hmac.new(k, p[:-32] + prev, hashlib.sha256).digest()
        assert p[-32:] == want, f"seq {e['seq']}"
        prev = p[-32:]


def test_intact_dump_passes(dump, tmp_path):
    key, img = dump
    rc, out, err = run_verify(key, img, tmp_path)
    assert rc == 0, out + err
    assert "0 finding(s): chain intact" in out


def test_wrong_key_fails_every_record(dump, tmp_path):
    _, img = dump
    other = tmp_path / "k2"
    other.write_text("11" * 32)
    rc, out, _ = run_verify(other, img, tmp_path)
    assert rc == 1
    assert out.count("tag does not verify") == len(committed(img))


def test_one_byte_modified(dump, tmp_path):
    key, img = dump
    e = committed(img)[1]
    pos = e["off"] + ibb_verify.HDR + 60  # inside the second record's fields
    bad = bytearray(img)
    bad[pos] ^= 0x01
    rc, out, _ = run_verify(key, bytes(bad), tmp_path)
    assert rc == 1 and f"seq {e['seq']}" in out and "CRC does not match" in out, out
    # the same change by someone who also fixes the store's CRC: the tag catches it
    n = len(e["payload"])
    crc_at = e["off"] + ibb_verify.HDR + ibb_verify.pad4(n)
    bad[crc_at:crc_at + 4] = struct.pack("<I", zlib.crc32(bytes(bad[e["off"] + 16:e["off"] + 16 + n])))
    rc, out, _ = run_verify(key, bytes(bad), tmp_path)
    lines = [ln for ln in out.splitlines() if ln.startswith("seq ")]
    assert rc == 1 and lines == [f"seq {e['seq']}: tag does not verify: record modified, or the record before "
                                 "it removed (or wrong key)"], out


def rebuild(img, order):
    """The journal rewritten with the given committed entries (header seq kept), as someone with a
    flash programmer could."""
    body = b"".join(entry_bytes(img, e) for e in order)
    return body + b"\xff" * (len(img) - len(body))


def test_two_records_swapped(dump, tmp_path):
    key, img = dump
    r = committed(img)
    rc, out, _ = run_verify(key, rebuild(img, [r[0], r[2], r[1]] + r[3:]), tmp_path)
    assert rc == 1, out
    assert "out of order" in out and "reordered" in out, out


def test_one_record_removed(dump, tmp_path):
    key, img = dump
    r = committed(img)
    rc, out, _ = run_verify(key, rebuild(img, [r[0]] + r[2:]), tmp_path)
    assert rc == 1, out
    assert f"seq {r[1]['seq']} missing" in out, out
    assert f"seq {r[2]['seq']}: tag does not verify" in out, out


def test_newest_removed_needs_the_anchor(dump, tmp_path):
    key, img = dump
    r = committed(img)
    cut = rebuild(img, r[:-1])
    rc, out, _ = run_verify(key, cut, tmp_path)
    assert rc == 0, "without an anchor the removal of the newest record is not visible (documented)"
    anchor = f"{r[-1]['seq']}:{r[-1]['payload'][-32:].hex()}"
    rc, out, _ = run_verify(key, cut, tmp_path, "--expect-last", anchor)
    assert rc == 1 and "newest record(s) removed" in out, out
    rc, out, _ = run_verify(key, img, tmp_path, "--expect-last", anchor)
    assert rc == 0, out


def test_bad_inputs_are_one_line_exit_2(dump, tmp_path):
    key, img = dump
    for data, what in ((b"", "empty file"), (img[:1000], "not a whole number")):
        rc, out, err = run_verify(key, data, tmp_path)
        assert rc == 2 and what in err and len(err.strip().splitlines()) == 1, err
    r = subprocess.run([sys.executable, str(VERIFY), "--key-file", str(key), str(tmp_path / "none.bin")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    rc, out, err = run_verify(tmp_path / "no-key.hex", img, tmp_path)
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    badkey = tmp_path / "bad.hex"
    badkey.write_text("zz")
    rc, out, err = run_verify(badkey, img, tmp_path)
    assert rc == 2 and "64 hex digits" in err


def entry(seq, payload):
    """One committed journal entry (firmware/record/store.h) around payload."""
    hdr = struct.pack("<III", ibb_verify.MAGIC, seq, len(payload))
    hdr += struct.pack("<I", zlib.crc32(hdr))
    body = payload + b"\xff" * (ibb_verify.pad4(len(payload)) - len(payload))
    return hdr + body + struct.pack("<II", zlib.crc32(payload), ibb_verify.COMMIT)


def test_older_format_2_records_still_verify(dump, tmp_path):
    """A store written by the firmware before format 3 (format 2: no gaps / reset-cause bytes), then
    a format 4 record of this firmware chained to it: the chain verifies across the formats."""
    key, img = dump
    k = bytes.fromhex(KEY_HEX)
    recs = committed(img)
    prev = bytes(32)
    out = b""
    for i, e in enumerate(recs):
        content = e["payload"][:-32]
        if i < len(recs) - 1:
            content = bytes([2]) + content[1:-4]  # as format 2: the 4 bytes after the raw window did not exist
        tag = hmac.new(k, content + prev, hashlib.sha256).digest()
        out += entry(e["seq"], content + tag)
        prev = tag
    img2 = out + b"\xff" * (len(img) - len(out))
    rc, txt, err = run_verify(key, img2, tmp_path)
    assert rc == 0, txt + err
    assert "0 finding(s): chain intact" in txt
    # and a format 2 record modified (tag kept) is caught like any other
    bad = bytearray(img2)
    bad[16 + 60] ^= 1
    first = recs[0]
    n = len(first["payload"]) - 4
    bad[16 + ibb_verify.pad4(n):16 + ibb_verify.pad4(n) + 4] = struct.pack("<I", zlib.crc32(bytes(bad[16:16 + n])))
    rc, txt, _ = run_verify(key, bytes(bad), tmp_path)
    assert rc == 1 and f"seq {first['seq']}: tag does not verify" in txt, txt
