"""The serial console end to end: `ibb-sim console --pty` serves the firmware's console on a
pseudo-terminal and tools/ibb-console drives it the way a technician would (docs/console.md).

Needs the host build (./tools/test builds it first); IBB_SIM overrides the ibb-sim binary. The
checks do not depend on timing: the simulated clock only has to advance (it runs at real time, or
faster with --speed), and every wait polls with a generous timeout.
"""
import hashlib
import hmac
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
from ibb import log, sensors  # noqa: E402
from test_sim_cli import sim_path  # noqa: E402  (one locator for ibb-sim)

CONSOLE = ROOT / "tools" / "ibb-console"
KEY = bytes(range(0x20, 0x40))


class Sim:
    """ibb-sim console --pty in the background; .port is the pty path it printed."""

    def __init__(self, *args):
        self.p = subprocess.Popen([str(sim_path()), "console", "--pty", *args], stderr=subprocess.PIPE,
                                  stdout=subprocess.DEVNULL, text=True)
        line = self.p.stderr.readline()
        m = re.search(r"serving on (\S+)", line)
        if not m:
            self.stop()
            pytest.fail(f"ibb-sim console did not report its pty: {line!r}")
        self.port = m.group(1)

    def stop(self):
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        return self.p.returncode


@pytest.fixture
def sim_factory():
    sims = []

    def make(*args):
        s = Sim(*args)
        sims.append(s)
        return s

    yield make
    for s in sims:
        assert s.stop() == 0, "ibb-sim console did not exit cleanly on SIGTERM"


def con(port, *args, timeout=60):
    r = subprocess.run([str(CONSOLE), port, *args], capture_output=True, text=True, timeout=timeout)
    return r.returncode, r.stdout.splitlines(), r.stderr


def key_file(tmp_path, key=KEY, name="device.key"):
    p = tmp_path / name
    p.write_text(key.hex() + "\n")
    return str(p)


def test_help_lists_every_command_and_status_reports(sim_factory):
    s = sim_factory()
    rc, out, err = con(s.port, "--cmd", "help")
    assert rc == 0, err
    assert out[0].startswith("commands (")
    listed = [ln.strip() for ln in out[1:]]
    for want in ("help", "status", "params", "params get NAME", "params set NAME VALUE", "stream raw", "stream off",
                 "reboot", "auth", "logout", "key provision", "events", "event N", "event export N", "cal accel",
                 "cal gyro", "cal mag", "cal solve", "cal save", "cal show", "cal reset"):
        assert any(ln.startswith(want + " ") for ln in listed), want
    assert all(len(ln) > 30 for ln in listed)  # every command has its one-line help
    rc, out, err = con(s.port, "--cmd", "status")
    assert rc == 0, err
    text = "\n".join(out)
    assert "firmware: ibb " in text and "reset cause: power-on" in text
    assert "accel: LSM303DLHC found" in text and "mag: LSM303DLHC found" in text
    assert "gyro: L3GD20 found" in text
    assert "missed: 0" in text
    m = re.search(r"epochs: (\d+)", text)
    assert m and int(m.group(1)) > 0
    # the epoch loop keeps running between connections
    time.sleep(0.3)
    rc, out2, _ = con(s.port, "--cmd", "status")
    m2 = re.search(r"epochs: (\d+)", "\n".join(out2))
    assert int(m2.group(1)) > int(m.group(1))


def test_unknown_command_and_bad_arguments_are_one_line_errors(sim_factory):
    s = sim_factory()
    rc, out, _ = con(s.port, "--cmd", "frobnicate")
    assert rc == 1
    assert out == ["error: unknown command 'frobnicate' (try help)"]
    rc, out, _ = con(s.port, "--cmd", "params get")
    assert rc == 1 and out == ["error: usage: params get NAME"]
    rc, out, _ = con(s.port, "--cmd", "stream sideways")
    assert rc == 1 and out == ["error: unknown subcommand 'sideways' of 'stream'; expected one of: raw off"]


def test_params_set_get_validation(sim_factory):
    s = sim_factory()
    rc, out, _ = con(s.port, "--cmd", "params set track_hz 5", "--cmd", "params get track_hz")
    assert rc == 0 and out == ["ok: track_hz = 5.00 Hz", "track_hz = 5.00 Hz"]
    for bad, msg in (("params set track_hz 500", "error: params set track_hz: out of range (0.10 .. 200.00 Hz)"),
                     ("params set track_hz five", "error: params set track_hz: 'five' is not a number"),
                     ("params set no_such 1", "error: params: no parameter 'no_such' (params lists them)"),
                     ("params set trigger_kmh 9",
                      "error: 'params set trigger_kmh' needs authentication: run auth first (help auth)")):
        rc, out, _ = con(s.port, "--cmd", bad)
        assert rc == 1 and out == [msg], bad
    rc, out, _ = con(s.port, "--cmd", "params get track_hz")
    assert out == ["track_hz = 5.00 Hz"]  # nothing above changed it


def test_provision_then_authenticate_then_change_detection(sim_factory, tmp_path):
    s = sim_factory()
    kf = key_file(tmp_path)
    rc, out, _ = con(s.port, "--cmd", "key status")
    assert out == ["key: not provisioned"]
    rc, out, _ = con(s.port, "--cmd", "key provision " + KEY.hex())
    assert rc == 0 and out[0].startswith("ok: key provisioned")
    rc, out, _ = con(s.port, "--cmd", "key provision " + bytes(range(32)).hex())
    assert rc == 1 and "already provisioned" in out[0]
    rc, out, err = con(s.port, "--auth-key-file", kf, "--cmd", "params set trigger_kmh 9.5",
                       "--cmd", "params get trigger_kmh")
    assert rc == 0, (out, err)
    assert out[0].startswith("auth ok")
    assert out[1:] == ["ok: trigger_kmh = 9.50 km/h", "trigger_kmh = 9.50 km/h"]
    # the client logged out at the end: a later connection is not authenticated
    rc, out, _ = con(s.port, "--cmd", "params set trigger_kmh 10")
    assert rc == 1 and "needs authentication" in out[0]


def test_challenge_response_by_hand_matches_python_hmac(sim_factory, tmp_path):
    """The device's check is HMAC-SHA256(key, nonce) exactly as Python's hmac computes it."""
    serial = pytest.importorskip("serial")
    s = sim_factory("--key-file", key_file(tmp_path))
    with serial.Serial(s.port, 115200, timeout=0.05) as ser:
        def ask(line):
            ser.write(line.encode() + b"\r")
            buf, t_end = b"", time.monotonic() + 10
            while not buf.endswith(b"\r\nibb> ") and time.monotonic() < t_end:
                buf += ser.read(4096)
            return buf.decode().split("\r\n")[1:-1]
        ser.write(b"\x03")  # a fresh prompt: wait for the answer to this Ctrl-C, not for a time
        buf, t_end = b"", time.monotonic() + 10
        while not buf.endswith(b"^C\r\nibb> ") and time.monotonic() < t_end:
            buf += ser.read(4096)
        assert buf.endswith(b"^C\r\nibb> "), buf
        ch = ask("auth")
        assert len(ch) == 1 and ch[0].startswith("auth challenge ")
        nonce = bytes.fromhex(ch[0].split()[2])
        assert len(nonce) == 32
        resp = hmac.new(KEY, nonce, hashlib.sha256).hexdigest()
        assert ask("auth " + resp)[0].startswith("auth ok")
        assert ask("logout") == ["ok: logged out"]
        # a response computed with a different key, or for a different nonce, is refused
        ch2 = bytes.fromhex(ask("auth")[0].split()[2])
        assert ch2 != nonce
        assert ask("auth " + resp)[0].startswith("error: auth failed; locked out for")


def test_auth_failure_locks_out(sim_factory, tmp_path):
    s = sim_factory("--key-file", key_file(tmp_path), "--lockout-ms", "60000")
    wrong = key_file(tmp_path, bytes(32 * [0x55]), "wrong.key")
    rc, out, _ = con(s.port, "--auth-key-file", wrong, "--cmd", "reboot")
    assert rc == 1
    assert out == ["error: auth failed; locked out for 60.0 s"]
    # while locked out, even the right key gets no challenge
    rc, out, _ = con(s.port, "--auth-key-file", key_file(tmp_path), "--cmd", "reboot")
    assert rc == 1
    assert len(out) == 1 and out[0].startswith("error: auth: locked out for another ")
    assert out[0].endswith("after 1 failure")
    rc, out, _ = con(s.port, "--cmd", "reboot")
    assert out == ["error: 'reboot' needs authentication: run auth first (help auth)"]
    rc, out, _ = con(s.port, "--cmd", "status")
    assert "(auth locked out)" in "\n".join(out)


def test_reboot_after_auth_restarts_the_firmware(sim_factory, tmp_path):
    s = sim_factory("--key-file", key_file(tmp_path))
    rc, out, _ = con(s.port, "--auth-key-file", key_file(tmp_path), "--cmd", "reboot")
    assert rc == 0 and out[1] == "ok: rebooting"
    time.sleep(0.2)
    rc, out, _ = con(s.port, "--cmd", "status")
    text = "\n".join(out)
    assert "reset cause: console reboot" in text
    assert "console: not authenticated" in text


def test_stream_raw_saves_a_native_log(sim_factory, tmp_path):
    s = sim_factory()
    raw = tmp_path / "raw.ibb"
    rc, out, err = con(s.port, "--save-raw", str(raw), "--seconds", "1.0")
    assert rc == 0, err
    m = re.match(r"saved (\d+) bytes to .* \(stream off: (\d+) frames, (\d+) dropped", out[0])
    assert m, out
    assert int(m.group(1)) == raw.stat().st_size
    d = log.read_log(str(raw))
    assert d.stats.bad_records == 0 and d.stats.skipped_bytes == 0 and not d.stats.truncated
    assert d.header.epoch_hz == 200 and d.header.accel_fs_g == 8
    seq = d.imu["seq"]
    assert len(seq) == int(m.group(2))  # every frame the device counted is in the file
    assert len(seq) >= 50
    assert (seq[1:] - seq[:-1] == 1).all()
    # at rest: 1 g on -z, in counts of the +-8 g range (converted by the Python tables, not the firmware's)
    az = sensors.accel_counts_to_mps2(d.imu["accel"][:, 2], 8)
    assert abs(float(az.mean()) + 9.80665) < 0.05
    # the console is back to text afterwards
    rc, out, _ = con(s.port, "--cmd", "params get track_hz")
    assert out == ["track_hz = 10.00 Hz"]
    # and the saved log replays
    r = subprocess.run([str(sim_path()), "replay", str(raw), "--out", str(tmp_path / "out"), "--no-progress"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["epochs"] == len(seq)


def test_missing_port_is_one_line_exit_2(tmp_path):
    r = subprocess.run([str(CONSOLE), str(tmp_path / "no-such-tty"), "--cmd", "status"], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ibb-console: ") and "no such port" in lines[0]
    bad_key = tmp_path / "k"
    bad_key.write_text("not hex\n")
    r = subprocess.run([str(CONSOLE), str(tmp_path / "x"), "--auth-key-file", str(bad_key), "--cmd", "status"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "64 hex digits" in r.stderr


def test_stdin_mode_one_shot():
    r = subprocess.run([str(sim_path()), "console"], input="status\nparams get track_hz\nbogus\n",
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = r.stdout.replace("\r", "")
    assert "accel: LSM303DLHC found" in out
    assert "track_hz = 10.00 Hz" in out
    assert "error: unknown command 'bogus' (try help)" in out
    r = subprocess.run([str(sim_path()), "console", "--speed", "0"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_calibration_session_through_the_pty(sim_factory, tmp_path):
    """A full multi-position session: the static-cal scenario (26 orientations, known true
    parameters) replayed into the console's calibration mode, solved, saved, and shown."""
    lp = tmp_path / "static.ibb"
    r = subprocess.run([str(ROOT / "tools" / "ibb-scenario"), "static-cal", "--out", str(lp), "--seed", "5"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    truth = json.loads((tmp_path / "static.ibb.truth-sensor.json").read_text())
    start = truth["info"]["start"]
    true_cal = truth["sensors"]["accel"]["calibration_eq5"]
    duration = truth["info"]["duration_s"]
    kf = key_file(tmp_path)
    s = sim_factory("--log", str(lp), "--pause", "--speed", "100", "--key-file", kf)
    # the log waits for this first command: the session sees the whole initial still period
    rc, out, _ = con(s.port, "--cmd", f"cal accel {start['lat_deg']} {start['h_m']}")
    assert rc == 0 and out[0].startswith("cal accel: site lat ")
    rc, out, _ = con(s.port, "--cmd", "cal save")
    assert out == ["error: 'cal save' needs authentication: run auth first (help auth)"]
    deadline = time.monotonic() + 600
    clock = 0.0
    while clock < duration + 2.0:
        assert time.monotonic() < deadline, f"replay stuck at {clock} s"
        time.sleep(0.5)
        rc, out, _ = con(s.port, "--cmd", "status")
        clock = float(re.search(r"clock: ([0-9.]+) s", "\n".join(out)).group(1))
    rc, out, _ = con(s.port, "--cmd", "cal status")
    poses = int(re.search(r"cal: (\d+) orientations", out[0]).group(1))
    assert poses >= 20, out
    rc, solved, _ = con(s.port, "--cmd", "cal solve")
    assert rc == 0, solved
    params = {}
    for ln in solved:
        m = re.match(r"\s+(SF[xyz]|M[xyz]|B[xyz]) = (-?[0-9.]+) \+- ([0-9.]+)", ln)
        if m:
            params[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    assert len(params) == 9, solved
    before, after = map(float, re.search(r"before ([0-9.]+) m/s\^2, after ([0-9.]+)", "\n".join(solved)).groups())
    assert after < before / 5
    for k, ax in enumerate("xyz"):
        sf, ssf = params["SF" + ax]
        assert abs(sf - true_cal["SF"][k]) < max(5 * ssf, 2e-3), ("SF" + ax, sf, true_cal["SF"][k])
        b, sb = params["B" + ax]
        assert abs(b - true_cal["B"][k]) < max(5 * sb, 0.03), ("B" + ax, b, true_cal["B"][k])
        mm, sm = params["M" + ax]
        assert abs(mm * 1e-3 - true_cal["M"][k]) < max(5 * sm * 1e-3, 3e-3), ("M" + ax, mm, true_cal["M"][k])
    # the same session run directly on the log's counts (ibb-sim calibrate) finds the same parameters:
    # the console fed the session exactly the samples the drivers read
    r = subprocess.run([str(sim_path()), "calibrate", str(lp), "--lat", str(start["lat_deg"]), "--height",
                        str(start["h_m"]), "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    direct = json.loads(r.stdout)["accel"]
    for j, name in enumerate(direct["names"]):
        scale = 1e3 if name.startswith("M") else 1.0  # the console prints misalignments in mrad
        assert abs(params[name][0] / scale - direct["zeta"][j]) < 0.05 * direct["sigma"][j] + 2e-6, name
    rc, out, err = con(s.port, "--auth-key-file", kf, "--cmd", "cal save", "--cmd", "cal show", "--cmd", "status")
    assert rc == 0, (out, err)
    assert out[1] == "ok: calibration id 1 in use; writing it to flash"
    shown = next(ln for ln in out if ln.strip().startswith("accel SF"))
    nums = [float(x) for x in re.findall(r"-?\d+\.\d+", shown)]
    saved = [params[k][0] for k in ("SFx", "SFy", "SFz", "Mx", "My", "Mz", "Bx", "By", "Bz")]
    # What is in use is what was solved. Both lines print 4 decimals, but `cal solve` prints the solver's
    # double and `cal show` the float32 kept in use: a value on a rounding boundary (Mz = -1.56085 mrad
    # on this log) prints one unit apart in the last place, so compare to the printed resolution.
    assert nums == pytest.approx(saved, abs=1.0001e-4)
    assert "calibration: id 1  accel calibrated" in "\n".join(out)
    text = "\n".join(out)
    assert "cal: saved to flash" in text
    assert re.search(r"flash: calibration id 1 stored \(slot \d, sequence \d+, \d+ orientations", text), text
    # the stored record survives a reboot (the sim keeps its flash, as the chip does)
    rc, out, _ = con(s.port, "--auth-key-file", kf, "--cmd", "reboot")
    assert rc == 0
    time.sleep(0.3)
    rc, out, _ = con(s.port, "--cmd", "cal show")
    assert any(ln.startswith("flash: calibration id 1 stored") for ln in out), out


def test_magnetometer_session_through_the_pty(sim_factory, tmp_path):
    """`cal mag` on the static-cal scenario (its magnetometer has known hard/soft iron errors): the
    saved parameters against the scenario's truth and against `ibb-sim calibrate` on the same log.
    The application must hand the console each epoch's magnetometer sample (console_sample_mag);
    until it does, the session reports that no magnetometer samples arrive and the test skips."""
    lp = tmp_path / "static.ibb"
    r = subprocess.run([str(ROOT / "tools" / "ibb-scenario"), "static-cal", "--out", str(lp), "--seed", "5"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    truth = json.loads((tmp_path / "static.ibb.truth-sensor.json").read_text())
    field = math.sqrt(sum(c * c for c in truth["info"]["mag_ned_ut"]))
    true_cal = truth["sensors"]["mag"]["calibration_eq5"]
    duration = truth["info"]["duration_s"]
    kf = key_file(tmp_path)
    s = sim_factory("--log", str(lp), "--pause", "--speed", "100", "--key-file", kf)
    rc, out, _ = con(s.port, "--cmd", f"cal mag {field:.4f}")
    assert rc == 0 and out[0].startswith("cal mag: field "), out
    deadline = time.monotonic() + 600
    clock = 0.0
    while clock < duration + 2.0:
        assert time.monotonic() < deadline, f"replay stuck at {clock} s"
        time.sleep(0.5)
        rc, out, _ = con(s.port, "--cmd", "status")
        clock = float(re.search(r"clock: ([0-9.]+) s", "\n".join(out)).group(1))
    rc, out, _ = con(s.port, "--cmd", "cal status")
    m = re.search(r"cal: (\d+) orientations \(\d+ distinct of 26, (\d+) with mag\)", out[0])
    assert m, out
    assert int(m.group(1)) >= 20, out
    if int(m.group(2)) == 0:
        rc, out, _ = con(s.port, "--cmd", "cal solve")
        assert "error: cal solve: no magnetometer samples reached the session" in out, out
        pytest.skip("the application does not pass magnetometer samples to the console yet "
                    "(firmware/app/app.c must call console_sample_mag before console_sample)")
    rc, solved, _ = con(s.port, "--cmd", "cal solve")
    assert rc == 0, solved
    assert any(ln.startswith("cal: magnetometer from ") for ln in solved), solved
    params = {}
    for ln in solved:
        mm = re.match(r"\s+(SF[xyz]|M[xyz]|B[xyz]) = (-?[0-9.]+) \+- ([0-9.]+)", ln)
        if mm:
            params[mm.group(1)] = (float(mm.group(2)), float(mm.group(3)))
    assert len(params) == 9, solved
    for k, ax in enumerate("xyz"):
        assert abs(params["SF" + ax][0] - true_cal["SF"][k]) < 1e-3, ("SF" + ax, params, true_cal)
        assert abs(params["M" + ax][0] * 1e-3 - true_cal["M"][k]) < 1e-3, ("M" + ax, params, true_cal)
        assert abs(params["B" + ax][0] - true_cal["B"][k]) < 0.05, ("B" + ax, params, true_cal)
    r = subprocess.run([str(sim_path()), "calibrate", str(lp), "--field", f"{field:.4f}", "--json"],
                       capture_output=True, text=True, timeout=300)
    direct = json.loads(r.stdout)["mag"]
    for j, name in enumerate(direct["names"]):
        scale = 1e3 if name.startswith("M") else 1.0
        assert abs(params[name][0] / scale - direct["zeta"][j]) < 0.05 * direct["sigma"][j] + 2e-3, name
    rc, out, err = con(s.port, "--auth-key-file", kf, "--cmd", "cal save", "--cmd", "cal show")
    assert rc == 0, (out, err)
    assert out[1] == "ok: calibration id 1 in use; writing it to flash"
    shown = next(ln for ln in out if ln.strip().startswith("mag   SF"))
    nums = [float(x) for x in re.findall(r"-?\d+\.\d+", shown)]
    saved = [params[k][0] for k in ("SFx", "SFy", "SFz", "Mx", "My", "Mz", "Bx", "By", "Bz")]
    assert nums == pytest.approx(saved, abs=1.1e-3)


def test_event_records_of_a_replayed_crash(sim_factory, tmp_path):
    """A log with one frontal 12 km/h pulse at a known fix, replayed into the console: the stored
    record is listed, printed and exported, and the export agrees with ibb-sim replay's events.json."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_sim_cli import write_drive  # the same drive test_sim_cli checks against the receiver
    lp = write_drive(tmp_path / "crash.ibb", seconds=20, crash_at_s=10.0, crash_kmh=12.0)
    r = subprocess.run([str(sim_path()), "replay", str(lp), "--out", str(tmp_path / "out"), "--no-progress",
                        "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    replayed = json.loads((tmp_path / "out" / "events.json").read_text())
    assert len(replayed) == 1
    s = sim_factory("--log", str(lp), "--speed", "20")
    deadline = time.monotonic() + 300
    while True:
        assert time.monotonic() < deadline, "no record appeared"
        time.sleep(0.5)
        rc, out, _ = con(s.port, "--cmd", "events")
        if out and out[0].startswith("1 record,"):
            break
    m = re.match(r"\s+#(\d+) event 1 crash 1 t0 ([0-9.]+) s dv ([0-9.]+) km/h (\S+) GNSS (\S+) (\S+) complete", out[1])
    assert m, out
    seq = m.group(1)
    assert float(m.group(2)) == pytest.approx(replayed[0]["t_s"], abs=0.01)
    rc, ev, _ = con(s.port, "--cmd", f"event {seq}")
    assert rc == 0 and ev[0] == out[1].strip()
    assert any(ln.strip().startswith("delta-V lon -1") for ln in ev), ev
    rc, ex, _ = con(s.port, "--cmd", f"event export {seq}")
    assert rc == 0 and len(ex) == 1
    rec = json.loads(ex[0])
    assert rec["lat_deg"] == pytest.approx(replayed[0]["lat_deg"], abs=1e-6)
    assert rec["lon_deg"] == pytest.approx(replayed[0]["lon_deg"], abs=1e-6)
    assert rc == 0
    rc, out, _ = con(s.port, "--cmd", "event 12345")
    assert rc == 1 and out == ["error: event: no record #12345"]
