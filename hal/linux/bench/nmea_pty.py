#!/usr/bin/env python3
"""Play an NMEA capture on a pseudo-terminal, as a receiver would on a UART (bench for ibb-linux).

Prints the slave's path on the first line of stdout, then writes the capture's sentences with one
second between receiver epochs (an epoch starts at each RMC or, without RMC, each GGA), and repeats
the capture --loops times (0: forever). '#' lines are skipped. Stops on SIGTERM/SIGINT.

With --ack it also plays the receiver's side of the UBX start-up: every UBX frame the program sends
(checksum verified) is answered with ACK-ACK, and each change of the line's rate (the pty carries the
slave's termios settings) is reported on stderr, so the baud switch can be watched.
"""
import argparse
import os
import pty
import select
import signal
import sys
import termios
import time

SPEEDS = {getattr(termios, f"B{b}"): b for b in
          (4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600) if hasattr(termios, f"B{b}")}


def ubx_ck(body: bytes) -> bytes:
    a = b = 0
    for x in body:
        a = (a + x) & 0xFF
        b = (b + a) & 0xFF
    return bytes((a, b))


class Receiver:
    def __init__(self, master: int, ack: bool):
        self.master, self.ack, self.buf, self.speed = master, ack, b"", None
        self.frames = 0

    def poll(self, timeout: float):
        """Wait up to timeout s for bytes from the program; answer UBX frames."""
        end = time.monotonic() + timeout
        while True:
            left = end - time.monotonic()
            r, _, _ = select.select([self.master], [], [], max(0.0, left))
            if r:
                try:
                    self.buf += os.read(self.master, 4096)
                except OSError:
                    return
                self._frames()
            self._speed()
            if left <= 0:
                return

    def _speed(self):
        try:
            sp = SPEEDS.get(termios.tcgetattr(self.master)[5], "?")
        except termios.error:
            return
        if sp != self.speed:
            self.speed = sp
            print(f"nmea_pty: line at {sp} baud", file=sys.stderr, flush=True)

    def _frames(self):
        while True:
            i = self.buf.find(b"\xb5\x62")
            if i < 0:
                self.buf = self.buf[-1:]
                return
            self.buf = self.buf[i:]
            if len(self.buf) < 6:
                return
            n = self.buf[4] | (self.buf[5] << 8)
            if len(self.buf) < 8 + n:
                return
            frame, self.buf = self.buf[:8 + n], self.buf[8 + n:]
            if ubx_ck(frame[2:6 + n]) != frame[6 + n:8 + n]:
                print("nmea_pty: UBX frame with a bad checksum", file=sys.stderr, flush=True)
                continue
            self.frames += 1
            cls, mid = frame[2], frame[3]
            print(f"nmea_pty: UBX {cls:02X} {mid:02X} len {n}", file=sys.stderr, flush=True)
            if self.ack:
                body = bytes((0x05, 0x01, 2, 0, cls, mid))
                os.write(self.master, b"\xb5\x62" + body + ubx_ck(body))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("capture", help="NMEA text file (one sentence a line)")
    ap.add_argument("--loops", type=int, default=1, help="times to play the capture (0: forever)")
    ap.add_argument("--period", type=float, default=1.0, help="seconds between receiver epochs")
    ap.add_argument("--ack", action="store_true", help="answer UBX frames with ACK-ACK")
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
    rx = Receiver(master, a.ack)
    n = 0
    try:
        while a.loops == 0 or n < a.loops:
            for l in lines:
                if l[:6] == starts:
                    rx.poll(a.period)
                os.write(master, l + b"\r\n")
            n += 1
    except (KeyboardInterrupt, OSError):
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
