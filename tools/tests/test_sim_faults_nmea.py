"""ibb-sim nmea (the receiver-capture checker) and ibb-sim replay --fault (fault injection through the
host board, so the real drivers and firmware meet the fault)."""
import json
import subprocess
from pathlib import Path

import pytest

from test_sim_cli import ROOT, sim_path, write_drive

SHARED_NMEA = ROOT.parent / "shared" / "data" / "nmea"


def nmea_lines(path):
    r = subprocess.run([str(sim_path()), "nmea", str(path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    objs = [json.loads(ln) for ln in r.stdout.splitlines()]
    return objs[:-1], objs[-1]["summary"]


@pytest.mark.parametrize("name", ["gr601-w.log", "ublox-lea-5h.log"])
def test_real_captures_parse_completely(name):
    path = SHARED_NMEA / name
    if not path.exists():
        pytest.skip(f"{path} not present (../shared/data is optional)")
    text = path.read_text()
    sentences = [ln for ln in text.splitlines() if ln.startswith("$")]
    comments = [ln for ln in text.splitlines() if ln.startswith("#")]
    objs, summary = nmea_lines(path)
    assert summary["rejected"] == 0
    assert summary["sentences"] == len(sentences)
    assert summary["comment_lines"] == len(comments)
    assert all(o["valid"] for o in objs)
    # the GGA of gr601-w.log at 14:32:52 decodes to 40 deg 02.10513' N, 75 deg 31.20562' W
    if name == "gr601-w.log":
        gga = next(o for o in objs if o["type"] == "GGA")
        assert gga["lat_deg"] == pytest.approx(40 + 2.10513 / 60, abs=1e-7)
        assert gga["lon_deg"] == pytest.approx(-(75 + 31.20562 / 60), abs=1e-7)
        assert gga["alt_msl_m"] == pytest.approx(183.8)
        assert gga["num_sv"] == 7 and gga["fix_quality"] == 1


def test_mixed_stream_with_ubx_and_damage(tmp_path):
    cfg_rate_5hz = bytes.fromhex("B5 62 06 08 06 00 C8 00 01 00 01 00 DE 6A")   # hardware.md worked frame
    ack = bytes.fromhex("B5 62 05 01 02 00 06 08") + bytes([0x16, 0x3F])         # ACK-ACK of CFG-RATE
    good = b"$GPRMC,143252.00,A,4002.10513,N,07531.20562,W,0.016,,241013,,,A*60\r\n"
    bad_ck = b"$GPRMC,143252.00,A,4002.10513,N,07531.20562,W,0.016,,241013,,,A*61\r\n"
    no_ck = b"$GPGGA,143252.00,4002.10513,N,07531.20562,W,1,07,1.72,183.8,M,-34.4,M,,\r\n"
    too_long = b"$GPTXT," + b"A" * 90 + b"*00\r\n"
    data = b"# a comment line\n" + good + cfg_rate_5hz + bad_ck + ack + no_ck + too_long + good
    p = tmp_path / "cap.bin"
    p.write_bytes(data)
    objs, summary = nmea_lines(p)
    assert summary["sentences"] == 2
    assert summary["ubx_frames"] == 2
    assert summary["rejected"] == 3
    assert summary["comment_lines"] == 1
    names = [o.get("name") for o in objs if o["type"] == "UBX"]
    assert names == ["CFG-RATE", "ACK-ACK"]
    ackobj = [o for o in objs if o.get("name") == "ACK-ACK"][0]
    assert (ackobj["ack_class"], ackobj["ack_id"]) == (6, 8)
    reasons = [o["reason"] for o in objs if not o["valid"]]
    assert len(reasons) == 3
    assert summary["rejected_by_reason"]  # every rejection is classified


def test_nmea_missing_file(tmp_path):
    r = subprocess.run([str(sim_path()), "nmea", str(tmp_path / "nope.log")], capture_output=True, text=True)
    assert r.returncode == 2 and "cannot open" in r.stderr and r.stderr.count("\n") == 1


def replay_faults(tmp_path, *faults, fix=True):
    lp = write_drive(tmp_path / "d.ibb", fix=fix)
    cmd = [str(sim_path()), "replay", str(lp), "--out", str(tmp_path / "out"), "--no-progress", "--quiet"]
    for f in faults:
        cmd += ["--fault", f]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    ev = json.loads((tmp_path / "out" / "events.json").read_text())
    return s, ev, r.stderr


def test_frozen_gyro_is_detected_for_exactly_its_window(tmp_path):
    s, ev, _ = replay_faults(tmp_path, "gyro-frozen@5:7")
    assert s["stale_samples"]["gyro"] == pytest.approx(400, abs=2)   # 2 s at 200 Hz
    assert s["sensor_errors"]["gyro"] == 0
    assert len(ev) == 1  # the accelerometer still sees the crash at 10 s


def test_i2c_nack_window_costs_accel_and_mag_then_recovers(tmp_path):
    s, ev, err = replay_faults(tmp_path, "i2c-nack@2:3")
    assert s["sensor_errors"]["accel"] == pytest.approx(200, abs=2)
    assert s["sensor_errors"]["mag"] == pytest.approx(200, abs=2)
    assert "lsm303dlhc" in err
    assert len(ev) == 1  # recovered before the crash


def test_nack_during_the_crash_loses_the_crash(tmp_path):
    # what the record honestly cannot contain: no accelerometer, no delta-V
    s, ev, _ = replay_faults(tmp_path, "i2c-nack@9.9:10.5")
    assert ev == []


def test_dropped_epochs_are_counted_as_missed(tmp_path):
    s, _, _ = replay_faults(tmp_path, "drop-epochs=100")
    assert s["dropped_epochs"] == pytest.approx(400, rel=0.25)     # 10 % of 4000
    assert s["missed_epochs"] == s["dropped_epochs"] or abs(s["missed_epochs"] - s["dropped_epochs"]) <= 3
    assert s["epochs"] + s["dropped_epochs"] == 4000


def test_silent_receiver_means_no_fix_but_detection_goes_on(tmp_path):
    s, ev, _ = replay_faults(tmp_path, "uart-silent")
    assert s["gnss"]["fixes"] == 0 and s["gnss"]["sentences"] == 0
    assert len(ev) == 1 and ev[0]["nav_state"] == "NONE"


def test_uart_noise_rejects_sentences_without_false_fixes(tmp_path):
    s, _, _ = replay_faults(tmp_path, "uart-noise=20000")    # 2 % of bytes have a flipped bit
    assert s["gnss"]["rejected"] > 0
    assert s["gnss"]["fixes"] < 20


def test_wrong_identity_at_boot_is_reported(tmp_path):
    s, ev, err = replay_faults(tmp_path, "gyro-id=0xD7")   # an L3GD20H is a different part
    assert "l3gd20: identity mismatch" in err
    assert s["sensor_errors"]["gyro"] > 3000
    assert len(ev) == 1  # the accelerometer alone still detects the crash


def test_clock_jump_is_a_missed_span(tmp_path):
    s, _, _ = replay_faults(tmp_path, "clock-jump=1000000@5")   # +1 s at t = 5 s
    assert s["missed_epochs"] == pytest.approx(199, abs=2)


@pytest.mark.parametrize("spec,needle", [
    ("bogus", "unknown fault"), ("drop-epochs", "needs a value"), ("drop-epochs=2000", "per mille"),
    ("i2c-nack=3", "takes no value"), ("gyro-id=0", "identity"), ("i2c-nack@5:2", "T1 > T0"),
])
def test_bad_fault_specs(tmp_path, spec, needle):
    r = subprocess.run([str(sim_path()), "replay", "x.ibb", "--out", str(tmp_path), "--fault", spec],
                       capture_output=True, text=True)
    assert r.returncode == 2 and needle in r.stderr and r.stderr.count("\n") == 1
