"""ibb-scenario: the scenario bench. A scenario (built-in or a JSON segment list) becomes

  LOG                    native log (tools/ibb/log.py): HEADER, NOTEs, IMU epochs at 200 Hz, UART NMEA
  LOG.truth.csv          ground truth at 200 Hz (or --truth-hz)
  LOG.events.csv         collisions and nuisance / environment events
  LOG.truth-sensor.json  the sensor error parameters used (for calibration tests)

See docs/scenarios.md. run() is the Python entry point used by the tests.
"""
import argparse
import dataclasses
import json
import math
import os
import sys
import time

import numpy as np

from .. import log as ibblog
from . import earth, gnss_model, imu_model, scenarios, trajectory
from .trajectory import ScenarioError

VERSION = "ibb-scenario 0.1"
HEADER_FW = "ibb-scenario"   # the header field holds 15 bytes: the version is in the NOTE
TRUTH_HEADER = "t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg"
EVENTS_HEADER = "t_s,kind,delta_v_kmh,direction,duration_ms,lat_deg,lon_deg,note"


@dataclasses.dataclass
class Result:
    truth: trajectory.Truth
    reads: dict
    sensors: imu_model.SensorSet
    fixes: list
    uart: list
    events: list
    header: ibblog.Header
    info: dict


class _Progress:
    def __init__(self, enabled):
        self.enabled = enabled
        self.t0 = time.monotonic()

    def __call__(self, what):
        if self.enabled:
            sys.stderr.write(f"\ribb-scenario: {time.monotonic() - self.t0:6.1f} s  {what:<24}")
            sys.stderr.flush()

    def done(self):
        if self.enabled:
            sys.stderr.write("\n")


def load_scenario(name=None, scenario_file=None, rng=None, minutes=None):
    if scenario_file is not None:
        try:
            with open(scenario_file, "r", encoding="utf-8") as f:
                doc = json.load(f)
        except OSError as e:
            raise ScenarioError(f"{scenario_file}: {e.strerror}") from None
        except json.JSONDecodeError as e:
            raise ScenarioError(f"{scenario_file}: bad JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
        except UnicodeDecodeError as e:
            raise ScenarioError(f"{scenario_file}: not UTF-8 text (byte {e.start}): not a scenario file") from None
        try:
            return scenarios.validate(doc)
        except ScenarioError as e:
            raise ScenarioError(f"{scenario_file}: {e}") from None
    return scenarios.builtin(name, rng, minutes)


def run(name=None, scenario_file=None, seed=1, minutes=None, gnss_hz=1.0, perfect=False,
        utc_start=None, baud=None, progress=None, header=None, scenario=None, mount_rpy_deg=None,
        header_mount_rpy_deg=None):
    """Generate everything in memory. Returns a Result."""
    progress = progress or (lambda what: None)
    ss = np.random.SeedSequence(seed)
    r_route, r_imu, r_gnss, r_vib = (np.random.default_rng(s) for s in ss.spawn(4))
    if scenario is None:
        scenario = load_scenario(name, scenario_file, r_route, minutes)
    elif not isinstance(scenario.get("start"), trajectory.Start):
        scenario = scenarios.validate(scenario)
    t_max = None if minutes is None or scenario["name"] in scenarios.PROCEDURAL else minutes * 60.0
    progress("segments")
    b = trajectory.Builder(scenario["start"]).build(scenario["segments"], t_max=t_max)
    truth = trajectory.assemble(b, mag_ned=scenario.get("mag_ned_ut"), t_max=t_max, progress=progress,
                                vib_rng=r_vib, roughness=scenario.get("road_roughness", 1.0))
    if header is None:
        header = ibblog.Header(fw_version=HEADER_FW)
        rpy = mount_rpy_deg if mount_rpy_deg is not None else scenario.get("mount_rpy_deg")
        if rpy is not None:
            c = trajectory.euler_to_dcm(*np.radians(np.asarray(rpy, dtype=np.float64)))
            # float32 in the header: keep exactly what the log will hold
            header.mount_c_vb = tuple(float(np.float32(v)) for v in c.reshape(-1))
    sset = imu_model.draw_sensors(r_imu, header, perfect=perfect)
    progress("sensors")
    reads = imu_model.sensor_reads(truth, sset, r_imu, header)
    true_mount = list(header.mount_c_vb)
    if header_mount_rpy_deg is not None:
        # the unit is installed as mount_rpy_deg but the header says header_mount_rpy_deg (a mounting
        # measured wrongly by hand): the signals above use the true one, the log carries this one
        c = trajectory.euler_to_dcm(*np.radians(np.asarray(header_mount_rpy_deg, dtype=np.float64)))
        header.mount_c_vb = tuple(float(np.float32(v)) for v in c.reshape(-1))
    progress("gnss")
    utc = utc_start or scenario.get("utc_start") or gnss_model.DEFAULT_UTC_START
    uart, fixes, gev, ginfo = gnss_model.simulate(truth, r_gnss, rate_hz=gnss_hz, utc_start=utc,
                                                  baud=baud, ttff_s=scenario.get("gnss_ttff_s", 3.0))
    events = sorted(truth.events + gev, key=lambda e: e.t_s)
    info = {"scenario": scenario["name"], "description": scenario["description"], "seed": seed,
            "minutes": minutes, "duration_s": truth.duration_s, "epochs": int(truth.epoch_index().size),
            "path_length_m": trajectory.path_length_m(truth), "gnss": ginfo,
            "start": dataclasses.asdict(scenario["start"]),
            "mag_ned_ut": (scenario.get("mag_ned_ut") or earth.default_mag_ned().tolist()),
            "perfect_sensors": perfect, "mount_c_vb_true": true_mount}
    return Result(truth, reads, sset, fixes, uart, events, header, info)


def _fmt_rows(cols, fmts):
    """Fast CSV body: one % format per row over Python lists."""
    fmt = ",".join(fmts) + "\n"
    rows = zip(*[c.tolist() for c in cols])
    return "".join(fmt % r for r in rows)


def write_truth_csv(path, truth, truth_hz=200):
    idx = truth.epoch_index()
    step = max(1, int(round(trajectory.EPOCH_HZ / truth_hz)))
    idx = idx[::step]
    cols = [truth.t[idx], np.degrees(truth.lat[idx]), np.degrees(truth.lon[idx]), truth.h[idx],
            truth.v_n[idx, 0], truth.v_n[idx, 1], truth.v_n[idx, 2], np.degrees(truth.roll[idx]),
            np.degrees(truth.pitch[idx]), np.degrees(truth.yaw[idx])]
    fmts = ["%.3f", "%.10f", "%.10f", "%.4f", "%.5f", "%.5f", "%.5f", "%.5f", "%.5f", "%.5f"]
    tmp = path + ".part"
    with open(tmp, "w", encoding="ascii", newline="") as f:
        f.write(TRUTH_HEADER + "\n")
        chunk = 200000
        for i in range(0, idx.size, chunk):
            f.write(_fmt_rows([c[i:i + chunk] for c in cols], fmts))
    os.replace(tmp, path)


def _csv_field(s):
    s = str(s)
    if any(c in s for c in ',"\n'):
        s = '"' + s.replace('"', '""') + '"'
    return s


def write_events_csv(path, truth, events):
    tmp = path + ".part"
    with open(tmp, "w", encoding="utf-8", newline="") as f:
        f.write(EVENTS_HEADER + "\n")
        for e in events:
            lat = math.degrees(float(np.interp(e.t_s, truth.t, truth.lat)))
            lon = math.degrees(float(np.interp(e.t_s, truth.t, truth.lon)))
            dv = "" if e.delta_v_kmh is None else f"{e.delta_v_kmh:.2f}"
            dur = "" if e.duration_ms is None else f"{e.duration_ms:.1f}"
            f.write(",".join([f"{e.t_s:.4f}", e.kind, dv, _csv_field(e.direction), dur, f"{lat:.9f}",
                              f"{lon:.9f}", _csv_field(e.note)]) + "\n")
    os.replace(tmp, path)


def write_outputs(res: Result, out, truth_hz=200, progress=None):
    progress = progress or (lambda what: None)
    progress("quantize")
    rec, qstats = imu_model.quantize(res.reads, res.header)
    res.info["quantization"] = qstats
    res.info["mount_c_vb"] = list(res.header.mount_c_vb)
    sensor_json = res.sensors.to_json()
    note1 = (f"{VERSION} scenario={res.info['scenario']} seed={res.info['seed']} "
             f"minutes={res.info['minutes']} perfect_sensors={res.info['perfect_sensors']} "
             f"gnss_hz={res.info['gnss']['rate_hz']} baud={res.info['gnss']['baud']} "
             f"utc_start={res.info['gnss']['utc_start']} start={res.info['start']}")
    note2 = "sensor-errors " + json.dumps(sensor_json, separators=(",", ":"))
    progress("log")
    with ibblog.LogWriter(out, res.header) as w:
        w.note(note1)
        # a NOTE is at most 4096 bytes: split the JSON if needed
        for i in range(0, len(note2.encode("utf-8")), 4000):
            w.note(note2.encode("utf-8")[i:i + 4000].decode("utf-8", errors="ignore"))
        w.write_merged(rec, res.uart)
    progress("truth csv")
    write_truth_csv(out + ".truth.csv", res.truth, truth_hz)
    write_events_csv(out + ".events.csv", res.truth, res.events)
    with open(out + ".truth-sensor.json", "w", encoding="utf-8") as f:
        json.dump({"generator": VERSION, "info": res.info, "sensors": sensor_json}, f, indent=1)
        f.write("\n")


def list_text():
    w = max(len(n) for n in scenarios.BUILTIN)
    return "".join(f"{n:<{w}}  {d}\n" for n, (_, d) in scenarios.BUILTIN.items())


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f"ibb-scenario: {message}\n")
        sys.exit(2)


def main(argv=None):
    ap = _Parser(prog="ibb-scenario", description="Generate a scenario: native log, truth, events.")
    ap.add_argument("name", nargs="?", help="built-in scenario (see --list)")
    ap.add_argument("--list", action="store_true", help="list the built-in scenarios")
    ap.add_argument("--scenario-file", metavar="FILE.json", help="a user-defined segment list")
    ap.add_argument("--out", metavar="LOG", help="output log path (also LOG.truth.csv, ...)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--minutes", type=float, default=None,
                    help="shorten: 'ideal' is regenerated to this length, others are truncated")
    ap.add_argument("--gnss-hz", type=float, default=1.0, help="fix rate 1..10 Hz")
    ap.add_argument("--baud", type=int, default=None, choices=gnss_model.BAUDS,
                    help="receiver UART baud (default: 9600 if the sentences fit, else faster)")
    ap.add_argument("--utc-start", default=None, help=f"UTC of t=0 (default {gnss_model.DEFAULT_UTC_START})")
    ap.add_argument("--truth-hz", type=float, default=200.0, help="truth CSV rate (decimates 200 Hz)")
    ap.add_argument("--mount-rpy", metavar="R,P,Y", default=None,
                    help="IMU mounting in the vehicle, ZYX Euler angles in degrees (default 0,0,0); "
                    "written to the header as C_vb")
    ap.add_argument("--header-mount-rpy", metavar="R,P,Y", default=None,
                    help="write this mounting (degrees) to the header instead of the true one (--mount-rpy): "
                    "a header mount error for testing the navigator's mounting estimate")
    ap.add_argument("--perfect-sensors", action="store_true", help="no sensor errors (noise, bias, "
                    "scale, misalignment); quantization and sample-and-hold remain")
    a = ap.parse_args(argv)
    if a.list:
        sys.stdout.write(list_text())
        return 0
    if (a.name is None) == (a.scenario_file is None):
        ap.error("give a scenario NAME or --scenario-file FILE.json (not both); --list shows the names")
    if not a.out:
        ap.error("--out LOG is required")
    if not 1.0 <= a.gnss_hz <= 10.0:
        ap.error("--gnss-hz must be within 1..10")
    if not 0 < a.truth_hz <= 200.0 or abs(200.0 / a.truth_hz - round(200.0 / a.truth_hz)) > 1e-9:
        ap.error("--truth-hz must divide 200 (200, 100, 50, 40, 25, 20, 10, ...)")
    if a.minutes is not None and not a.minutes > 0:
        ap.error("--minutes must be positive")
    if a.seed < 0:
        ap.error("--seed must be >= 0")
    def rpy(opt, text):
        try:
            v = [float(x) for x in text.split(",")]
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ValueError
        except ValueError:
            ap.error(f"{opt} {text!r}: expected three numbers R,P,Y in degrees")
        return v
    mount = None if a.mount_rpy is None else rpy("--mount-rpy", a.mount_rpy)
    header_mount = None if a.header_mount_rpy is None else rpy("--header-mount-rpy", a.header_mount_rpy)
    if a.utc_start is not None:
        try:
            gnss_model.parse_utc(a.utc_start)
        except ValueError as e:
            ap.error(str(e))
    d = os.path.dirname(os.path.abspath(a.out))
    try:
        os.makedirs(d, exist_ok=True)     # like `mkdir -p`: README examples write into out/
    except OSError as e:
        sys.stderr.write(f"ibb-scenario: {a.out}: cannot create directory {d}: {e.strerror}\n")
        return 2
    if os.path.isdir(a.out):
        sys.stderr.write(f"ibb-scenario: {a.out}: is a directory (give a log file path)\n")
        return 2
    prog = _Progress(sys.stderr.isatty())
    try:
        t0 = time.monotonic()
        res = run(a.name, a.scenario_file, seed=a.seed, minutes=a.minutes, gnss_hz=a.gnss_hz,
                  perfect=a.perfect_sensors, utc_start=a.utc_start, baud=a.baud, progress=prog,
                  mount_rpy_deg=mount, header_mount_rpy_deg=header_mount)
        write_outputs(res, a.out, a.truth_hz, progress=prog)
        prog.done()
        n_coll = sum(e.kind == "collision" for e in res.events)
        sys.stderr.write(
            f"ibb-scenario: {res.info['scenario']}: {res.info['duration_s']:.1f} s, "
            f"{res.info['epochs']} epochs, {res.info['path_length_m'] / 1000:.2f} km, "
            f"{n_coll} collisions, {res.info['gnss']['valid_fixes']}/{res.info['gnss']['fix_epochs']} "
            f"fixes, {time.monotonic() - t0:.1f} s wall -> {a.out}\n")
    except ScenarioError as e:
        prog.done()
        sys.stderr.write(f"ibb-scenario: {e}\n")
        return 2
    except (OSError, ValueError) as e:
        prog.done()
        sys.stderr.write(f"ibb-scenario: {e}\n")
        return 2
    except KeyboardInterrupt:
        prog.done()
        sys.stderr.write("ibb-scenario: interrupted (no complete output written)\n")
        return 130
    return 0
