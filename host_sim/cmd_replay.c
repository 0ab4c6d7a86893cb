/* ibb-sim replay: option parsing; the work is in replay.c. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "collision/detector.h"
#include "replay.h"

int cmd_replay(int argc, char **argv)
{
    replay_options_t o = {0};
    o.track_hz = 10.0;
    o.nmea_hz = 1.0;
    o.detector = -1;
    o.progress = isatty(STDERR_FILENO) != 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--out") == 0 && i + 1 < argc) {
            o.out_dir = argv[++i];
        } else if (strcmp(a, "--track-hz") == 0 && i + 1 < argc) {
            char *end;
            o.track_hz = strtod(argv[++i], &end);
            if (*end != '\0' || !(o.track_hz > 0.0) || o.track_hz > 200.0) {
                fprintf(stderr, "ibb-sim: --track-hz: expected a rate in (0, 200], got '%s'\n", argv[i]);
                return 2;
            }
        } else if (strcmp(a, "--nmea") == 0) {
            o.nmea = true;
        } else if (strcmp(a, "--nmea-hz") == 0 && i + 1 < argc) {
            char *end;
            o.nmea = true;
            o.nmea_hz = strtod(argv[++i], &end);
            if (*end != '\0' || !(o.nmea_hz > 0.0) || o.nmea_hz > 200.0) {
                fprintf(stderr, "ibb-sim: --nmea-hz: expected a rate in (0, 200], got '%s'\n", argv[i]);
                return 2;
            }
        } else if (strcmp(a, "--fault") == 0 && i + 1 < argc) {
            if (faults_parse(&o.faults, argv[++i]) != 0) {
                return 2;
            }
        } else if (strcmp(a, "--detector") == 0 && i + 1 < argc) {
            detector_mode_t m;
            if (detector_mode_parse(argv[++i], &m) != 0) {
                fprintf(stderr, "ibb-sim: --detector: expected 'paper' or 'delta_v', got '%s'\n", argv[i]);
                return 2;
            }
            o.detector = (int)m;
        } else if ((strcmp(a, "--key-file") == 0 || strcmp(a, "--store-dump") == 0) && i + 1 < argc) {
            if (a[2] == 'k') {
                o.key_file = argv[++i];
            } else {
                o.store_dump = argv[++i];
            }
        } else if (strcmp(a, "--strict") == 0) {
            o.strict = true;
        } else if (strcmp(a, "--quiet") == 0) {
            o.quiet = true;
        } else if (strcmp(a, "--progress") == 0) {
            o.progress = true;
        } else if (strcmp(a, "--no-progress") == 0) {
            o.progress = false;
        } else if (a[0] == '-') {
            fprintf(stderr, "ibb-sim: replay: unknown option '%s'\n", a);
            return 2;
        } else if (o.log_path == NULL) {
            o.log_path = a;
        } else {
            fprintf(stderr, "ibb-sim: replay: unexpected argument '%s'\n", a);
            return 2;
        }
    }
    if (o.log_path == NULL || o.out_dir == NULL) {
        fprintf(stderr, "ibb-sim: replay: needs LOG and --out DIR (ibb-sim --help)\n");
        return 2;
    }
    if (o.nmea && o.nmea_hz > o.track_hz) {
        fprintf(stderr, "ibb-sim: --nmea-hz %g is above --track-hz %g: sentences come from the nav outputs\n",
                o.nmea_hz, o.track_hz);
        return 2;
    }
    return replay_run(&o);
}
