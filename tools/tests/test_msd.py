"""eCall MSD decoder (tools/ibb/msd.py) against a hand-derived UPER vector and malformed input."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ibb import msd  # noqa: E402


def hand_vector():
    """The MSD of: message 1, automatic, not a test call, position trusted, M1, VIN 17 x '0',
    gasoline only, timestamp 0, position (0, 0), direction 0, no optional fields. Bit by bit:
    6 bits of extension/optional flags (0), message id 00000001, 1 0 1, vehicle-type extension 0 and
    index 0000, VIN 102 zero bits, propulsion extension 0, presence 1000000, value 1, timestamp 32
    zeros, latitude 0 - (-2^31) = 1 then 31 zeros, longitude the same, direction 8 zeros: 237 bits,
    30 bytes. Set bits: 13, 14, 16 (byte 1 = 0x06, byte 2 = 0x80), 125 (byte 15 = 0x04),
    132 (byte 16 = 0x08), 165 (byte 20 = 0x04), 197 (byte 24 = 0x04)."""
    body = bytearray(30)
    body[1], body[2], body[15], body[16], body[20], body[24] = 0x06, 0x80, 0x04, 0x08, 0x04, 0x04
    return bytes([2, 30]) + bytes(body)


def test_hand_vector_decodes_to_its_fields():
    d = msd.decode(hand_vector())
    s = d["msdStructure"]
    assert d["id"] == 2 and d["length"] == 32
    assert s["messageIdentifier"] == 1
    assert s["control"] == {"automaticActivation": True, "testCall": False, "positionCanBeTrusted": True,
                            "vehicleType": 1, "vehicleTypeName": "passengerVehicleClassM1"}
    assert s["vin"] == "0" * 17
    assert s["vehiclePropulsionStorageType"]["gasolineTankPresent"] is True
    assert sum(s["vehiclePropulsionStorageType"].values()) == 1
    assert s["timestamp"] == 0
    assert s["vehicleLocation"] == {"positionLatitude": 0, "positionLongitude": 0}
    assert s["vehicleDirection"] == 0
    assert "recentVehicleLocationN1" not in s and "numberOfPassengers" not in s


@pytest.mark.parametrize("mutate, why", [
    (lambda b: b[:-1], "says 30 bytes"),
    (lambda b: bytes([3]) + b[1:], "format version"),
    (lambda b: b + b"\x00", "after the MSD"),
    (lambda b: b[:2] + bytes([b[2] | 0x80]) + b[3:], "extension present"),
    (lambda b: b[:2] + bytes([b[2] | 0x40]) + b[3:], "optionalAdditionalData"),
    (lambda b: b[:4] + bytes([b[4] | 0x03, b[5] | 0xF0]) + b[6:], "VIN character"),
    (lambda b: b[:31] + bytes([b[31] | 0x01]), "padding"),
    (lambda b: bytes(141), "longer than"),
])
def test_malformed_is_refused_with_the_reason(mutate, why):
    with pytest.raises(msd.MsdError, match=why):
        msd.decode(mutate(hand_vector()))


def test_cli(capsys):
    assert msd.main([hand_vector().hex()]) == 0
    assert '"vin": "00000000000000000"' in capsys.readouterr().out
    assert msd.main(["zz"]) == 1
    assert "msd:" in capsys.readouterr().err
