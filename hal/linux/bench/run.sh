#!/usr/bin/env bash
# Run ibb-linux without hardware: the sensor buses answered by libibb_fakebus.so (LD_PRELOAD), the
# receiver played from an NMEA capture on a pseudo-terminal by nmea_pty.py.
#   hal/linux/bench/run.sh BUILD_DIR CAPTURE [ibb-linux options, e.g. --epochs 2000 --raw-log x.ibb]
# BUILD_DIR is the linux preset's build directory (build/linux). NMEA_PTY_ACK=1 makes the played
# receiver acknowledge the UBX start-up frames (and report the line's baud changes on stderr).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
if [ "$#" -lt 2 ]; then
  echo "usage: $0 BUILD_DIR CAPTURE [ibb-linux options]" >&2
  exit 2
fi
build="$1"; capture="$2"; shift 2
prog="$build/hal/linux/ibb-linux"
lib="$build/hal/linux/libibb_fakebus.so"
for f in "$prog" "$lib"; do
  [ -e "$f" ] || { echo "run.sh: $f: not built (cmake --build --preset linux)" >&2; exit 2; }
done
py=python3
[ -x "$here/../../../.venv/bin/python" ] && py="$here/../../../.venv/bin/python"
tmp="$(mktemp -d)"
feeder=""
cleanup() {
  if [ -n "$feeder" ]; then kill "$feeder" 2>/dev/null || true; wait "$feeder" 2>/dev/null || true; fi
  rm -rf "$tmp"
}
trap cleanup EXIT
: > "$tmp/bus"
ack=()
[ "${NMEA_PTY_ACK:-0}" = 1 ] && ack=(--ack)
"$py" "$here/nmea_pty.py" --loops 0 "${ack[@]}" "$capture" > "$tmp/pty" &
feeder=$!
for _ in $(seq 50); do [ -s "$tmp/pty" ] && break; sleep 0.1; done
pts="$(head -n1 "$tmp/pty")"
[ -n "$pts" ] || { echo "run.sh: the NMEA player did not start" >&2; exit 2; }
rc=0
LD_PRELOAD="$lib" "$prog" --i2c "$tmp/bus" --spi "$tmp/bus" --gnss "$pts" "$@" || rc=$?
exit "$rc"
