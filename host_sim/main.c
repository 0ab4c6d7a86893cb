/* ibb-sim: command line. See `ibb-sim --help` and docs/outputs.md. */
#include <stdio.h>
#include <string.h>

#include "commands.h"

static const sim_command_t k_commands[] = {
    {"replay", "replay LOG --out DIR [--track-hz HZ] [--nmea [--nmea-hz HZ]] [--detector paper|delta_v] [--fault SPEC]... [--strict] [--quiet] [--progress|--no-progress] [--key-file FILE] [--store-dump FILE]",
     "run the firmware against a native log; writes track.csv, events.json, track.geojson, track.kml,\n"
     "      summary.json; --nmea also track.nmea (RMC, GGA, GST of the fused solution, default 1 Hz).\n"
     "      --fault NAME[=VALUE][@T0[:T1]] injects a fault on the host board (times in log seconds): i2c-nack,\n"
     "      i2c-stuck, spi-garbage, accel-id=0xNN, mag-id=0xNN, gyro-id=0xNN, accel-frozen, mag-frozen,\n"
     "      gyro-frozen, uart-silent, uart-noise=PPM, uart-loss=PPM, drop-epochs=PERMILLE, late-epochs=US,\n"
     "      clock-jump=US (host_sim/faults.h)",
     cmd_replay},
    {"wavelet", "wavelet --wavelet haar|db2|db4|bior2.2 --levels L [--denoise hard|soft]", "lifting wavelet transform of numbers on stdin (pywt.wavedec order, periodization) or the de-noised signal", cmd_wavelet},
    {"calibrate", "calibrate LOG [--lat DEG] [--height M] [--json] | calibrate --poses FILE|- --gravity G [--json]", "multi-position accelerometer calibration of a static-cal log (static detection, Powell's dog leg)", cmd_calibrate},
    {"console", "console [--pty] [--log LOG [--pause]] [--speed X] [--key-file FILE] [--lockout-ms MS]",
     "the serial console (docs/console.md) with the epoch loop running, on stdin/stdout or a pseudo-terminal",
     cmd_console},
    {"nmea", "nmea FILE",
     "parse a raw receiver capture (NMEA + UBX; '#' lines are comments): one JSON object per sentence or frame",
     cmd_nmea},
};

static void usage(FILE *f)
{
    fputs("usage: ibb-sim COMMAND [ARGS]   (ibb-sim --version, ibb-sim --help)\n\n", f);
    for (size_t i = 0; i < sizeof(k_commands) / sizeof(k_commands[0]); i++) {
        fprintf(f, "  ibb-sim %s\n      %s\n", k_commands[i].usage, k_commands[i].summary);
    }
    fputs("\nExit status: 0 ok, 1 ran with problems (e.g. --strict and bad records), 2 unusable input or usage.\n"
          "Formats: docs/log-format.md (input), docs/outputs.md (outputs).\n",
          f);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "help") == 0) {
        usage(stdout);
        return 0;
    }
    if (strcmp(argv[1], "--version") == 0) {
        printf("ibb-sim %s\n", IBB_FW_VERSION);
        return 0;
    }
    for (size_t i = 0; i < sizeof(k_commands) / sizeof(k_commands[0]); i++) {
        if (strcmp(argv[1], k_commands[i].name) == 0) {
            return k_commands[i].run(argc - 2, argv + 2);
        }
    }
    fprintf(stderr, "ibb-sim: unknown command '%s' (try ibb-sim --help)\n", argv[1]);
    return 2;
}
