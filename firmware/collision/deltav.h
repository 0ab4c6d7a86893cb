/*
 * Delta-V collision trigger in the manner of 49 CFR Part 563 (figures in
 * ../shared/reference/algorithms.md section 4): an always-running window over the
 * gravity-compensated horizontal acceleration in the vehicle frame.
 *   time zero: cumulative delta-V exceeds t0_kmh within t0_window_ms;
 *   trigger:   |delta-V| (longitudinal or lateral, or with `resultant` the horizontal resultant)
 *              >= trigger_kmh within trigger_window_ms;
 *   end:       resultant delta-V over t0_window_ms falls to <= end_kmh;
 *   multi-event: an event starting within multi_event_s of the previous one is numbered in the
 *   same crash.
 * Fixed-size ring buffer, float32, no heap. Input is in m/s^2 at the epoch rate; each sample is
 * integrated over its real interval from the timestamps (bounded by max_gap_ms), so a missed epoch
 * does not lose its share of the pulse. Windows are counted in samples.
 */
#ifndef IBB_DELTAV_H
#define IBB_DELTAV_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define DELTAV_MAX_WINDOW 64u   /* epochs: 150 ms at 200 Hz is 30 */
#define DELTAV_PULSE_LEN 26u    /* 0..250 ms at 100 Hz */

typedef struct deltav_config {
    float epoch_hz;
    float trigger_kmh;          /* 8 */
    float trigger_window_ms;    /* 150 */
    float t0_kmh;               /* 0.8 */
    float t0_window_ms;         /* 20 */
    float end_kmh;              /* 0.8 per t0_window */
    float max_event_ms;         /* 300: record length for max delta-V */
    float multi_event_s;        /* 5 */
    /* Extensions (defaults keep the plain Part 563 behaviour above). */
    bool resultant;             /* trigger on the horizontal resultant instead of lon or lat alone */
    float lookback_ms;          /* at time zero, start the cumulative sum this far back (0: t0_window) */
    float baseline_tau_s;       /* > 0: subtract the pre-event mean acceleration (EMA with this time
                                 * constant, frozen while armed) so steady braking or cornering is not
                                 * counted as impact delta-V; 0: off */
    float max_gap_ms;           /* 50: each sample is integrated over the real interval since the
                                 * previous one (a missed epoch's share is bridged by the next
                                 * sample); an interval longer than this is not integrated across
                                 * (the sample counts one nominal period) and is counted in the
                                 * event's gaps; 0: a fixed 1/epoch_hz per sample (no timestamps) */
} deltav_config_t;

typedef struct deltav_event {
    uint32_t event_no;          /* 1, 2, ... since boot */
    uint32_t crash_no;          /* events within multi_event_s share a crash number */
    uint64_t t0_us;             /* time zero */
    uint64_t trigger_us;        /* when the trigger threshold was crossed */
    uint64_t end_us;
    float dv_lon_kmh, dv_lat_kmh;   /* cumulative from t0 to end (signed) */
    float max_dv_kmh;               /* maximum resultant cumulative delta-V */
    float max_dv_ms;                /* its time after t0 */
    float pulse_lon_kmh[DELTAV_PULSE_LEN]; /* cumulative longitudinal delta-V, 0..250 ms every 10 ms */
    float pulse_lat_kmh[DELTAV_PULSE_LEN];
    uint32_t clipped_samples;
    float since_prev_s;             /* time since the previous event, -1 for the first */
    float dv_vert_kmh;              /* cumulative vertical delta-V t0..end (rollover-like events) */
    float max_dv_vert_kmh;          /* its largest magnitude */
    uint8_t mode;                   /* detector_mode_t of the rule that produced it (detector.h) */
    uint8_t tier;                   /* 0: >= trigger_kmh, 1: low-speed tier (detector.h) */
    uint8_t gaps;                   /* sample intervals > max_gap_ms inside the event (not bridged), saturating */
    uint8_t reserved;
} deltav_event_t;

typedef enum { DELTAV_IDLE = 0, DELTAV_ARMED, DELTAV_TRIGGERED } deltav_phase_t;

typedef struct deltav {
    deltav_config_t cfg;
    uint16_t win_n, t0_n, end_n, max_n;  /* window lengths in epochs */
    float ring[DELTAV_MAX_WINDOW][3]; /* per-epoch dv, km/h: longitudinal, lateral, vertical */
    uint16_t head;
    uint32_t filled;
    deltav_phase_t phase;
    deltav_event_t cur;
    float cum[3];                    /* cumulative dv since time zero, km/h (axes as ring) */
    float base[3];                   /* baseline per-epoch dv (EMA), km/h */
    float base_alpha;
    uint16_t look_n;
    uint32_t since_t0;
    uint32_t quiet;
    uint32_t events;
    uint32_t crashes;
    uint64_t last_t0_us;
    bool have_prev;
    bool have_t;
    uint64_t last_t_us;              /* the previous sample's time (real-interval integration) */
    uint32_t gaps_total;             /* intervals longer than max_gap_ms since init */
} deltav_t;

void deltav_config_default(deltav_config_t *c, float epoch_hz);
int deltav_init(deltav_t *d, const deltav_config_t *c);
/* One epoch. a_lon/a_lat: gravity-compensated vehicle-frame acceleration, m/s^2.
 * Returns 1 when an event record completed (copied to *out), 0 otherwise.
 * *triggered_now is set on the epoch the trigger threshold is crossed (latency: 0 epochs). */
int deltav_update(deltav_t *d, uint64_t t_us, float a_lon_mps2, float a_lat_mps2, bool clipped,
                  bool *triggered_now, deltav_event_t *out);
/* The same with the vertical axis (a[0] lon, a[1] lat, a[2] vertical, vehicle frame, m/s^2). The
 * vertical delta-V is recorded, it does not trigger. */
int deltav_update3(deltav_t *d, uint64_t t_us, const float a_mps2[3], bool clipped, bool *triggered_now,
                   deltav_event_t *out);
/* Cumulative delta-V of the event being measured (0 when idle), km/h. */
void deltav_current(const deltav_t *d, float *lon_kmh, float *lat_kmh);

#ifdef __cplusplus
}
#endif
#endif
