#!/usr/bin/env python3
"""Play an NMEA capture on a pseudo-terminal, as a receiver would on a UART (bench for ibb-linux).

Prints the slave's path on the first line of stdout, then writes the capture's sentences with one
second between receiver epochs (an epoch starts at each RMC or, without RMC, each GGA), and repeats
the capture --loops times (0: forever). '#' lines are skipped. Stops on SIGTERM/SIGINT.
"""
import argparse
import os
import pty
import signal
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("capture", help="NMEA text file (one sentence a line)")
    ap.add_argument("--loops", type=int, default=1, help="times to play the capture (0: forever)")
    ap.add_argument("--period", type=float, default=1.0, help="seconds between receiver epochs")
    a = ap.parse_args()
    try:
        with open(a.capture, "rb") as f:
            lines = [l.strip() for l in f if l.startswith(b"$")]
    except OSError as e:
        print(f"nmea_pty: {a.capture}: {e.strerror}", file=sys.stderr)
        return 2
    if not lines:
        print(f"nmea_pty: {a.capture}: no NMEA sentences", file=sys.stderr)
        return 2
    starts = b"$GPRMC" if any(l.startswith(b"$GPRMC") for l in lines) else b"$GPGGA"
    master, slave = pty.openpty()
    print(os.ttyname(slave), flush=True)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    n = 0
    try:
        while a.loops == 0 or n < a.loops:
            for l in lines:
                if l[:6] == starts:
                    time.sleep(a.period)
                os.write(master, l + b"\r\n")
            n += 1
    except (KeyboardInterrupt, OSError):
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
