"""The fault campaign (tools/ibb-faults --quick) and the NMEA rewriting it relies on
(tools/ibb/logmutate.py), checked against independent references: the XOR checksum computed
here, distances from ibb.eval's ellipsoidal ENU offset, dates from Python's datetime.

Needs ibb-sim (IBB_SIM, else build/host, else build/host-release: what ./tools/test builds)."""
import json
import math
import subprocess
import sys

import pytest

from test_sim_cli import ROOT, sim_path

sys.path.insert(0, str(ROOT / "tools"))
from ibb import eval as ibbeval  # noqa: E402
from ibb import log as ibblog  # noqa: E402
from ibb import logmutate  # noqa: E402
from ibb.faultcampaign import KNOWN_GAPS  # noqa: E402


def xor(body: bytes) -> int:
    c = 0
    for b in body:
        c ^= b
    return c


def split(s: bytes):
    assert s.startswith(b"$") and s.endswith(b"\r\n")
    body, ck = s[1:-2].split(b"*")
    assert int(ck, 16) == xor(body), s
    return body.decode().split(",")


RMC = b"$GPRMC,090200.00,A,4529.77980,N,07333.50883,W,1.634,55.90,140524,,,A*41\r\n"
GGA = b"$GPGGA,235959.50,4529.77980,N,07333.50883,W,1,11,1.05,20.1,M,-32.0,M,,*5D\r\n"


def fix_gga():
    f = GGA[1:].split(b"*")[0]
    return b"$" + f + b"*%02X\r\n" % xor(f)


@pytest.mark.parametrize("dist,bearing", [(50, 90), (150, 0), (500, 225)])
def test_multipath_offset_is_the_asked_distance_and_bearing(dist, bearing):
    op = logmutate.parse_op(f"multipath=0:10:{dist}:{bearing}")
    out = logmutate.mutate_bytes(RMC, [op], 5.0, {})
    f0, f1 = split(RMC), split(out)
    lat0 = int(f0[3][:2]) + float(f0[3][2:]) / 60
    lon0 = -(int(f0[5][:3]) + float(f0[5][3:]) / 60)
    lat1 = int(f1[3][:2]) + float(f1[3][2:]) / 60
    lon1 = -(int(f1[5][:3]) + float(f1[5][3:]) / 60)
    e, n = ibbeval.enu_offset(lat1, lon1, lat0, lon0)
    # spherical offset vs the WGS-84 ENU of ibb.eval: within 0.5 % plus the 5-decimal rounding (~2 cm)
    assert math.hypot(e, n) == pytest.approx(dist, rel=5e-3, abs=0.05)
    assert math.degrees(math.atan2(e, n)) % 360 == pytest.approx(bearing % 360, abs=0.5)
    assert f1[7:] == f0[7:] and f1[1] == f0[1]        # speed, course, date, time untouched


def test_outside_the_window_nothing_changes_and_damaged_sentences_stay_damaged():
    op = logmutate.parse_op("multipath=10:20:150:90")
    assert logmutate.mutate_bytes(RMC, [op], 9.99, {}) == RMC
    bad = RMC.replace(b"*41", b"*42")
    assert logmutate.mutate_bytes(bad, [op], 15.0, {}) == bad
    ubx = bytes.fromhex("B5 62 05 01 02 00 06 08 16 3F")
    out = logmutate.mutate_bytes(ubx + RMC + ubx, [op], 15.0, {})
    assert out.startswith(ubx) and out.endswith(ubx) and out != ubx + RMC + ubx


def test_time_jump_carries_into_the_date():
    g = fix_gga()
    op = logmutate.parse_op("time-jump=0:1")
    assert split(logmutate.mutate_bytes(g, [op], 1.0, {}))[1] == "000000.50"
    back = logmutate.parse_op("time-jump=0:-86400")
    f = split(logmutate.mutate_bytes(RMC, [back], 1.0, {}))
    assert f[1] == "090200.00" and f[9] == "130524"
    fwd = logmutate.parse_op("time-jump=0:3600")
    f = split(logmutate.mutate_bytes(RMC, [fwd], 1.0, {}))
    assert f[1] == "100200.00" and f[9] == "140524"


def test_absurd_kinds():
    far = split(logmutate.mutate_bytes(RMC, [logmutate.parse_op("absurd=0:1:far")], 0.5, {}))
    assert far[3:7] == ["8959.40000", "N", "17959.40000", "E"]
    null = split(logmutate.mutate_bytes(fix_gga(), [logmutate.parse_op("absurd=0:1:null")], 0.5, {}))
    assert null[2:6] == ["0000.00000", "N", "00000.00000", "E"]
    alt = split(logmutate.mutate_bytes(fix_gga(), [logmutate.parse_op("absurd=0:1:alt")], 0.5, {}))
    assert alt[9] == "99999.9"


@pytest.mark.parametrize("spec,needle", [("bogus=1", "unknown mutation"), ("multipath=1:2:3", "needs"),
                                         ("absurd=5:2:far", "T1 > T0"), ("time-jump=x:3", "not a number")])
def test_bad_specs(spec, needle):
    with pytest.raises(logmutate.MutateError, match=needle):
        logmutate.parse_op(spec)


def test_mutated_log_keeps_every_imu_record(tmp_path):
    from test_sim_cli import write_drive
    src = write_drive(tmp_path / "d.ibb", seconds=8, crash_at_s=6.0)
    dst = tmp_path / "m.ibb"
    counts = logmutate.mutate_log(src, dst, [logmutate.parse_op("multipath=2:5:100:45")])
    a, b = ibblog.read_log(src), ibblog.read_log(dst)
    assert (a.imu == b.imu).all() and len(a.uart) == len(b.uart)
    assert counts["sentences"] == 6   # RMC and GGA of the fixes at 2, 3, 4 s
    assert [t for t, _ in a.uart] == [t for t, _ in b.uart]
    assert b.notes[-1].startswith("logmutate multipath=2:5:100:45")


def test_quick_campaign_every_row_passes(tmp_path):
    """Every row PASS, except the findings listed in KNOWN_GAPS (which must still fail: a fixed gap
    shows up as FAIL until the list is updated), a power-cut row whose owner's test is not built and
    the watchdog rows when the qemu-m4 image (or QEMU) is not there."""
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "ibb-faults"), "--quick", "--json",
                        "--sim", str(sim_path()), "--work", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode in (0, 1), r.stderr[-2000:]
    rows = json.loads(r.stdout)
    assert len(rows) >= 25
    bad = [f"{x['fault']}: {x['result']}: {x['measured']}" for x in rows
           if not (x["result"] == "PASS" or (x["result"] == "KNOWN" and x["fault"] in KNOWN_GAPS)
                   or (x["result"] == "SKIP" and x["fault"].startswith(("power cut", "watchdog"))))]
    assert not bad, "\n".join(bad)
    names = {x["fault"] for x in rows}
    for must in ("i2c-nack", "i2c-stuck", "spi-garbage", "gyro-id", "accel-frozen", "uart-silent", "uart-loss",
                 "drop-epochs", "late-epochs", "clock-jump", "multipath-50m", "multipath-500m",
                 "gnss-absurd-null", "gnss-time-jump+3600", "power cut: record write"):
        assert must in names
