/* ibb-sim replay: native log -> host board -> firmware app -> output files (docs/outputs.md). */
#ifndef IBB_SIM_REPLAY_H
#define IBB_SIM_REPLAY_H

#include <stdbool.h>
#include <stdint.h>

#include "faults.h"

typedef struct replay_options {
    const char *log_path;
    const char *out_dir;
    double track_hz;      /* default 10 */
    bool nmea;            /* --nmea: also write track.nmea */
    double nmea_hz;       /* --nmea-hz: sentence epochs per second of log time (default 1, <= track_hz) */
    bool strict;          /* exit 1 when any record was bad */
    bool quiet;           /* no human summary */
    bool progress;        /* progress on stderr (default: when stderr is a terminal) */
    sim_faults_t faults;  /* --fault SPEC (host_sim/faults.h) */
    int detector;         /* --detector: -1 firmware default, else a detector_mode_t */
    const char *key_file;   /* --key-file: device key (64 hex digits) for the record chain */
    const char *store_dump; /* --store-dump: write the event-record flash region here (tools/ibb-verify) */
} replay_options_t;

/* Returns the process exit status (0, 1 or 2); errors are printed as one line on stderr. */
int replay_run(const replay_options_t *opt);

#endif
