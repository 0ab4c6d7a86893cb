"""Every command-line tool given a missing file, a file of the wrong format, an empty file and a
truncated file: one line on stderr naming the file, a non-zero exit status, no traceback, and no
output left behind that looks complete.

The tools are run as a user runs them (the executables in tools/, ibb-sim from the build), not
through the test's own Python, so a tool that cannot start on its own fails here too."""
import json
import os
import subprocess
import sys

import pytest

from test_sim_cli import ROOT, sim_path, write_drive

TOOLS = ROOT / "tools"
PY = sys.executable


def run(cmd, timeout=120, stdin=subprocess.DEVNULL):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, stdin=stdin)


def one_line_error(r, needle=None):
    err = r.stderr.strip("\n")
    assert r.returncode != 0, f"exit 0 on bad input: {r.stderr}"
    assert "Traceback" not in r.stderr, r.stderr
    assert err and len(err.splitlines()) == 1, f"not one line: {r.stderr!r}"
    if needle:
        assert needle in err, err


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A good drive with its replay, and the four kinds of bad file made from it."""
    d = tmp_path_factory.mktemp("bad")
    good = write_drive(d / "good.ibb", seconds=12, crash_at_s=6.0)
    r = run([sim_path(), "replay", good, "--out", d / "run", "--quiet", "--no-progress"])
    assert r.returncode == 0, r.stderr
    data = good.read_bytes()
    (d / "empty").write_bytes(b"")
    (d / "text.csv").write_text("t_s,x\n0,1\n")
    (d / "binary.bin").write_bytes(bytes(range(256)) * 4)
    (d / "trunc_header.ibb").write_bytes(data[:100])          # inside the HEADER record
    (d / "trunc_mid.ibb").write_bytes(data[:len(data) // 2 + 7])  # inside an IMU frame
    return d


def cut_inside_last_field(src, dst, after=3000):
    """Cut a text file three characters before a line end: the last row keeps its field count."""
    b = src.read_bytes()
    i = b.index(b"\n", after)
    dst.write_bytes(b[:i - 3])
    return dst


# ---- ibb-sim ---------------------------------------------------------------------------------

@pytest.mark.parametrize("name,needle", [("nope.ibb", "cannot open"), ("empty", "empty file"),
                                         ("text.csv", "bad magic"), ("trunc_header.ibb", "HEADER")])
def test_sim_replay_refuses(inputs, name, needle):
    out = inputs / f"out-{name}"
    r = run([sim_path(), "replay", inputs / name, "--out", out, "--quiet", "--no-progress", "--nmea"])
    assert r.returncode == 2
    one_line_error(r, needle)
    assert not any((out / f).exists() for f in ("track.csv", "events.json", "summary.json", "track.geojson",
                                                 "track.nmea"))
    assert not out.exists() or not list(out.glob("*.part"))


def test_sim_replay_truncated_log_is_replayed_and_says_so(inputs):
    # a log cut by a power failure is the normal end of a field log: replayed, flagged, --strict fails
    out = inputs / "out-trunc"
    r = run([sim_path(), "replay", inputs / "trunc_mid.ibb", "--out", out, "--quiet", "--no-progress"])
    assert r.returncode == 0 and "truncated" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert json.loads((out / "summary.json").read_text())["truncated"] is True
    r = run([sim_path(), "replay", inputs / "trunc_mid.ibb", "--out", inputs / "out-trunc2", "--quiet",
             "--no-progress", "--strict"])
    assert r.returncode == 1


@pytest.mark.parametrize("name,code,needle", [("nope.log", 2, "cannot open"), ("empty", 1, "empty file"),
                                              ("good.ibb", 2, "native .ibb log"), ("binary.bin", 1, "no valid NMEA")])
def test_sim_nmea_refuses(inputs, name, code, needle):
    r = run([sim_path(), "nmea", inputs / name])
    assert r.returncode == code
    one_line_error(r, needle)


@pytest.mark.parametrize("name", ["nope.ibb", "empty", "text.csv", "trunc_header.ibb"])
def test_sim_calibrate_refuses(inputs, name):
    r = run([sim_path(), "calibrate", inputs / name])
    assert r.returncode == 2
    one_line_error(r, name)


@pytest.mark.parametrize("args", [["--log", "nope.ibb"], ["--log", "empty"], ["--log", "text.csv"],
                                  ["--key-file", "nope.key"], ["--key-file", "empty"]])
def test_sim_console_refuses(inputs, args):
    r = run([sim_path(), "console", args[0], inputs / args[1]], timeout=30)
    assert r.returncode == 2
    one_line_error(r, args[1])


# ---- tools/ ------------------------------------------------------------------------------------

def _imu_csv(d):
    rows = ["t_s,ax_mps2,ay_mps2,az_mps2,gx_rads,gy_rads,gz_rads"]
    rows += [f"{k * 0.005:.3f},0.01,0.02,-9.81,0.001,0.002,0.003" for k in range(400)]
    p = d / "imu.csv"
    p.write_text("\n".join(rows) + "\n")
    return p


@pytest.mark.parametrize("kind", ["missing", "wrong", "empty", "truncated"])
def test_import_refuses_and_leaves_no_log(inputs, kind):
    imu = {"missing": inputs / "nope.csv", "wrong": inputs / "good.ibb", "empty": inputs / "empty"}.get(kind)
    if kind == "truncated":
        good = _imu_csv(inputs)
        imu = inputs / "imu_trunc.csv"
        imu.write_bytes(good.read_bytes()[:1000])     # ends inside a row
    out = inputs / f"imp-{kind}.ibb"
    r = run([TOOLS / "ibb-import", "--imu", imu, "--out", out])
    assert r.returncode == 2
    one_line_error(r, imu.name)
    assert not out.exists() and not (inputs / f"imp-{kind}.ibb.part").exists()


def test_import_good_csv_still_works(inputs):
    # the same tool on a good file, so the refusals above are not a tool that refuses everything
    r = run([TOOLS / "ibb-import", "--imu", _imu_csv(inputs), "--out", inputs / "imp-good.ibb"])
    assert r.returncode == 0, r.stderr
    assert (inputs / "imp-good.ibb").exists()


def _truth(inputs):
    """A small truth CSV for the good drive (it stands still)."""
    p = inputs / "good.truth.csv"
    if not p.exists():
        lines = ["t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg"]
        lines += [f"{k * 0.1:.3f},45.4946000000,-73.5627000000,20.0,0,0,0,0,0,0" for k in range(121)]
        p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("kind", ["missing", "wrong", "empty", "truncated"])
def test_eval_refuses_a_bad_truth(inputs, kind):
    truth = {"missing": inputs / "nope.csv", "wrong": inputs / "good.ibb", "empty": inputs / "empty"}.get(kind)
    if kind == "truncated":
        truth = cut_inside_last_field(_truth(inputs), inputs / "truth_trunc.csv", 2000)
    r = run([TOOLS / "ibb-eval", "--run", inputs / "run", "--truth", truth])
    assert r.returncode == 2
    one_line_error(r, truth.name)
    r = run([TOOLS / "ibb-eval", "--run", inputs / "run", "--truth", _truth(inputs)])
    assert r.returncode == 0, r.stderr


def _bad_run(inputs, kind, what):
    """A copy of the good run directory with one file made bad."""
    d = inputs / f"run-{what}-{kind}"
    d.mkdir(exist_ok=True)
    for f in (inputs / "run").iterdir():
        (d / f.name).write_bytes(f.read_bytes())
    p = d / what
    if kind == "missing":
        p.unlink()
    elif kind == "wrong":
        p.write_bytes(bytes(range(256)))
    elif kind == "empty":
        p.write_bytes(b"")
    else:
        if what.endswith(".json"):
            p.write_bytes(p.read_bytes()[:len(p.read_bytes()) // 2])
        else:
            cut_inside_last_field(inputs / "run" / what, p, 1000)
    return d


@pytest.mark.parametrize("kind", ["missing", "wrong", "empty", "truncated"])
@pytest.mark.parametrize("what", ["events.json", "track.csv"])
def test_eval_refuses_a_bad_run(inputs, kind, what):
    r = run([TOOLS / "ibb-eval", "--run", _bad_run(inputs, kind, what), "--truth", _truth(inputs)])
    assert r.returncode == 2
    one_line_error(r, what)


@pytest.mark.parametrize("kind", ["missing", "wrong", "empty", "truncated"])
def test_report_refuses(inputs, kind):
    r = run([TOOLS / "ibb-report", _bad_run(inputs, kind, "events.json")])
    assert r.returncode == 2
    one_line_error(r, "events.json")


@pytest.mark.parametrize("kind", ["missing", "wrong", "empty", "truncated"])
@pytest.mark.parametrize("what", ["events.json", "track.csv"])
def test_plot_refuses_and_writes_no_plot(inputs, kind, what):
    out = inputs / f"plots-{what}-{kind}"
    r = run([TOOLS / "ibb-plot", _bad_run(inputs, kind, what), "--out-dir", out], timeout=300)
    assert r.returncode == 2
    one_line_error(r, what)
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("kind", ["missing", "wrong", "empty", "truncated"])
def test_scenario_file_refuses_and_writes_nothing(inputs, kind):
    f = {"missing": inputs / "nope.json", "wrong": inputs / "good.ibb", "empty": inputs / "empty"}.get(kind)
    if kind == "truncated":
        f = inputs / "scen_trunc.json"
        f.write_text('{"name": "x", "segments": [{"type": "stop", "duration_s": 5}, {"type": "cru')
    out = inputs / f"scen-{kind}.ibb"
    r = run([TOOLS / "ibb-scenario", "--scenario-file", f, "--out", out], timeout=300)
    assert r.returncode == 2
    one_line_error(r, f.name)
    assert not list(inputs.glob(f"scen-{kind}.ibb*"))


@pytest.mark.parametrize("args,needle", [
    (["/dev/nonexistent-ibb-port", "--cmd", "status"], "no such port"),
    ([], "no port given"),
    (["/dev/null", "--auth-key-file", "nope.key", "--cmd", "status"], "nope.key"),
    (["/dev/null", "--auth-key-file", "empty", "--cmd", "status"], "empty"),
    (["/dev/null", "--auth-key-file", "text.csv", "--cmd", "status"], "text.csv"),
])
def test_console_client_refuses(inputs, args, needle):
    if not (TOOLS / "ibb-console").exists():
        pytest.skip("tools/ibb-console not present")
    args = [str(inputs / a) if a in ("nope.key", "empty", "text.csv") else a for a in args]
    env = dict(os.environ)
    env.pop("IBB_CONSOLE_PORT", None)
    r = subprocess.run([str(TOOLS / "ibb-console"), *args], capture_output=True, text=True, timeout=30,
                       env=env, stdin=subprocess.DEVNULL)
    assert r.returncode == 2
    one_line_error(r, needle)


# ---- this issue's own tools ---------------------------------------------------------------------

@pytest.mark.parametrize("name,needle", [("nope.ibb", "cannot open"), ("empty", "bad magic"),
                                         ("text.csv", "bad magic"), ("trunc_header.ibb", "HEADER")])
def test_logmutate_and_logcat_refuse(inputs, name, needle):
    out = inputs / f"mut-{name}.ibb"
    r = run([PY, TOOLS / "ibb" / "logmutate.py", inputs / name, out, "--op", "multipath=1:2:100:0"])
    assert r.returncode == 2
    one_line_error(r, needle)
    assert not out.exists() and not (inputs / f"mut-{name}.ibb.part").exists()
    out = inputs / f"cat-{name}.ibb"
    r = run([PY, TOOLS / "ibb" / "logcat.py", out, inputs / "good.ibb", inputs / name])
    assert r.returncode == 2
    one_line_error(r, needle)
    assert not out.exists() and not (inputs / f"cat-{name}.ibb.part").exists()


def test_faults_campaign_without_a_simulator(inputs):
    r = run([TOOLS / "ibb-faults", "--quick", "--sim", inputs / "no-sim", "--work", inputs / "camp"])
    assert r.returncode == 2
    one_line_error(r, "no-sim")
