/* ibb-sim: command line. See `ibb-sim --help` and docs/outputs.md. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "replay.h"

static void usage(FILE *f)
{
    fputs("usage: ibb-sim replay LOG --out DIR [--track-hz HZ] [--strict] [--quiet] [--progress|--no-progress]\n"
          "       ibb-sim --version\n"
          "\n"
          "replay  run the firmware against a native log (docs/log-format.md) through the host board's\n"
          "        virtual sensors and UART; writes DIR/track.csv, events.json, track.geojson, summary.json\n"
          "        (docs/outputs.md). Exit 0 ok, 1 bad records with --strict, 2 log unusable.\n",
          f);
}

static int cmd_replay(int argc, char **argv)
{
    replay_options_t o = {0};
    o.track_hz = 10.0;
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
        fprintf(stderr, "ibb-sim: replay: needs LOG and --out DIR\n");
        usage(stderr);
        return 2;
    }
    return replay_run(&o);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0) {
        usage(stdout);
        return 0;
    }
    if (strcmp(argv[1], "--version") == 0) {
        printf("ibb-sim %s\n", IBB_FW_VERSION);
        return 0;
    }
    if (strcmp(argv[1], "replay") == 0) {
        return cmd_replay(argc - 2, argv + 2);
    }
    fprintf(stderr, "ibb-sim: unknown command '%s'\n", argv[1]);
    usage(stderr);
    return 2;
}
