"""Decoder of the eCall Minimum Set of Data (EN 15722, MSD format version 2, ASN.1 UPER) that the
firmware encodes from an event record (firmware/record/msd.c; events.json `msd_hex`).

Written from the ASN.1 structure (not from the C encoder): ECallMessage { id INTEGER (0..255),
msd OCTET STRING }, the OCTET STRING holding MSDMessage { msdStructure, optionalAdditionalData
OPTIONAL, ... }. Unconstrained-length OCTET STRING, extension markers and the additional-data
container are handled as far as this firmware uses them: an extension bit that is set, or
additional data, is reported as an error rather than guessed.

    python -m ibb.msd HEX      prints the decoded fields as JSON
"""
from __future__ import annotations

import json
import sys

VIN_ALPHABET = "0123456789ABCDEFGHJKLMNPRSTUVWXYZ"
PROPULSION = ("gasolineTankPresent", "dieselTankPresent", "compressedNaturalGas", "liquidPropaneGas",
              "electricEnergyStorage", "hydrogenStorage", "otherStorage")
VEHICLE_TYPES = ("passengerVehicleClassM1", "busesAndCoachesClassM2", "busesAndCoachesClassM3",
                 "lightCommercialVehiclesClassN1", "heavyDutyVehiclesClassN2", "heavyDutyVehiclesClassN3",
                 "motorcyclesClassL1e", "motorcyclesClassL2e", "motorcyclesClassL3e", "motorcyclesClassL4e",
                 "motorcyclesClassL5e", "motorcyclesClassL6e", "motorcyclesClassL7e")
MAX_BYTES = 140
INVALID_POSITION = 0x7FFFFFFF


class MsdError(ValueError):
    pass


class _Bits:
    def __init__(self, data: bytes):
        self.data = data
        self.pos = 0

    def take(self, n: int) -> int:
        if self.pos + n > len(self.data) * 8:
            raise MsdError(f"truncated: needs {n} bits at bit {self.pos}, has {len(self.data) * 8}")
        v = 0
        for _ in range(n):
            byte = self.data[self.pos // 8]
            v = (v << 1) | ((byte >> (7 - self.pos % 8)) & 1)
            self.pos += 1
        return v

    def constrained(self, lo: int, hi: int) -> int:
        """X.691 constrained whole number: offset from lo in the minimum number of bits."""
        rng = hi - lo + 1
        n = (rng - 1).bit_length()
        return lo + self.take(n) if n else lo


def _ext_bit(b: _Bits, what: str) -> None:
    if b.take(1):
        raise MsdError(f"{what}: extension present (not produced by this firmware)")


def decode_msd_structure(b: _Bits) -> dict:
    _ext_bit(b, "MSDStructure")
    has_n1, has_n2, has_pass = b.take(1), b.take(1), b.take(1)
    out = {"messageIdentifier": b.constrained(0, 255)}
    ctl = {"automaticActivation": bool(b.take(1)), "testCall": bool(b.take(1)),
           "positionCanBeTrusted": bool(b.take(1))}
    _ext_bit(b, "VehicleType")
    vt = b.take(4)  # 13 root values -> 4 bits
    if vt >= len(VEHICLE_TYPES):
        raise MsdError(f"vehicleType index {vt} out of range")
    ctl["vehicleType"] = vt + 1
    ctl["vehicleTypeName"] = VEHICLE_TYPES[vt]
    out["control"] = ctl
    vin = []
    for _ in range(17):  # isowmi(3) isovds(6) isovisModelyear(1) isovisSeqPlant(7), 6 bits per char
        k = b.take(6)
        if k >= len(VIN_ALPHABET):
            raise MsdError(f"VIN character index {k} out of the permitted alphabet")
        vin.append(VIN_ALPHABET[k])
    out["vin"] = "".join(vin)
    _ext_bit(b, "VehiclePropulsionStorageType")
    present = [b.take(1) for _ in PROPULSION]
    prop = {}
    for name, p in zip(PROPULSION, present):
        prop[name] = bool(b.take(1)) if p else False  # DEFAULT FALSE
    out["vehiclePropulsionStorageType"] = prop
    out["timestamp"] = b.constrained(0, 4294967295)
    lat = b.constrained(-2147483648, 2147483647)
    lon = b.constrained(-2147483648, 2147483647)
    out["vehicleLocation"] = {"positionLatitude": lat, "positionLongitude": lon}
    out["latitude_deg"] = None if lat == INVALID_POSITION else lat / 3600000.0
    out["longitude_deg"] = None if lon == INVALID_POSITION else lon / 3600000.0
    out["vehicleDirection"] = b.constrained(0, 255)
    for key, has in (("recentVehicleLocationN1", has_n1), ("recentVehicleLocationN2", has_n2)):
        if has:
            out[key] = {"latitudeDelta": b.constrained(-512, 511), "longitudeDelta": b.constrained(-512, 511)}
    if has_pass:
        out["numberOfPassengers"] = b.constrained(0, 255)
    return out


def decode(data: bytes) -> dict:
    """ECallMessage bytes -> dict. Raises MsdError with the reason on anything malformed."""
    data = bytes(data)
    if len(data) > MAX_BYTES:
        raise MsdError(f"{len(data)} bytes: longer than the {MAX_BYTES} an MSD may have")
    b = _Bits(data)
    version = b.take(8)
    if version not in (1, 2):
        raise MsdError(f"ECallMessage id {version}: not an MSD format version this decoder knows")
    first = b.take(8)
    if first & 0x80:
        raise MsdError("OCTET STRING length of 128 or more (an MSD is at most 140 bytes in all)")
    inner = data[2:2 + first]
    if len(inner) != first:
        raise MsdError(f"msd OCTET STRING says {first} bytes, {len(inner)} present")
    if len(data) != 2 + first:
        raise MsdError(f"{len(data) - 2 - first} bytes after the MSD")
    ib = _Bits(inner)
    _ext_bit(ib, "MSDMessage")
    if ib.take(1):
        raise MsdError("optionalAdditionalData present (not produced by this firmware)")
    msd = decode_msd_structure(ib)
    pad = len(inner) * 8 - ib.pos
    if pad >= 8 or (pad and ib.take(pad) != 0):
        raise MsdError("padding after the MSD structure is not 0-7 zero bits")
    return {"id": version, "length": len(data), "msdStructure": msd}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m ibb.msd HEX", file=sys.stderr)
        return 2
    try:
        data = bytes.fromhex(argv[0])
        print(json.dumps(decode(data), indent=2))
    except (ValueError, MsdError) as e:
        print(f"msd: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
