/* Output writers for ibb-sim: CSV/JSON/GeoJSON, written to DIR/name.part and renamed when whole. */
#ifndef IBB_SIM_WRITERS_H
#define IBB_SIM_WRITERS_H

#include <stdbool.h>
#include <stdio.h>

#include "collision/deltav.h"
#include "drivers/nmea_emit.h"
#include "nav/nav.h"

typedef struct out_file {
    FILE *f;
    char path[1024];
    char part[1040];
} out_file_t;

int out_open(out_file_t *o, const char *dir, const char *name);
/* Flush, close and rename into place; returns 0 or -1 (message printed). */
int out_commit(out_file_t *o);
/* Close and delete the partial file. */
void out_abort(out_file_t *o);

void write_track_header(FILE *f);
void write_track_row(FILE *f, const nav_output_t *n);
/* pre, lon with 9 decimals, sep, lat with 9 decimals, sep, h with 2 decimals, post: the coordinates of
 * track.geojson and track.kml (printf's "%.9f" and "%.2f"; pre, sep and post shorter than 64 bytes together). */
void write_coord3(FILE *f, const char *pre, double lon_deg, double lat_deg, double h_m, const char *sep,
                  const char *post);
/* ISO-8601 UTC of a nav output (normalising seconds past 60); false when not valid. */
bool nav_utc_iso(const nav_output_t *n, char *buf, size_t cap);
void write_event_json(FILE *f, const deltav_event_t *ev, const nav_output_t *at_t0, const char *trigger,
                      const char *indent);
/* The same plus the keys that come from the stored record: its journal sequence number (< 0: not
 * stored), the trigger threshold in km/h and the eCall MSD as hex (NULL: none). */
void write_event_json_ex(FILE *f, const deltav_event_t *ev, const nav_output_t *at_t0, const char *trigger,
                         double trigger_kmh, long record_seq, const char *msd_hex, const char *indent);
/* track.nmea (docs/outputs.md): the encoder's input for one nav output. last_fix (NULL: none yet)
 * gives the geoid separation and the satellites, and in GNSS state the HDOP. */
void nmea_fix_from_nav(const nav_output_t *n, const gnss_fix_t *last_fix, nmea_emit_fix_t *out);
/* RMC, GGA, GST of one nav output; returns 0 or the encoder's negative IBB_E* (nothing written). */
int write_nmea_epoch(FILE *f, const nav_output_t *n, const gnss_fix_t *last_fix);
void json_string(FILE *f, const char *s);
void json_num(FILE *f, double v, int decimals); /* null when not finite */

#endif
