/*
 * Collision detector facade: one call per epoch, one of two rules selected by mode.
 *
 *   DETECTOR_DELTA_V (default): the Part 563 style delta-V trigger (deltav.h) on the horizontal
 *     resultant of the gravity-compensated acceleration, with
 *       - a low-speed setting: deltav.trigger_kmh defaults to 4.5 km/h within 150 ms (5 km/h less a
 *         10 % scale-factor margin) for the paper's 3.5 m/s collisions; set it to 8 for the plain
 *         Part 563 trigger. Events below tier_kmh (8) are marked tier 1 (low-speed);
 *       - nuisance rejection: time zero needs 0.8 km/h in 20 ms (11 m/s^2 sustained: harsh braking,
 *         cornering and lane changes never arm), the trigger needs a net velocity change (a pothole,
 *         a speed bump, a door slam or a knock is a symmetric ring whose window sum stays near 0),
 *         the pre-event mean acceleration is subtracted (braking does not add to a shock), and a
 *         free fall of the unit (|specific force| < freefall_mps2 for freefall_ms) vetoes the
 *         trigger for veto_s (a dropped unit hits the floor with a real, one-sided delta-V);
 *       - clipped samples enter with their clipped value (a lower bound of the delta-V) and are
 *         counted in the event.
 *   DETECTOR_PAPER: the paper's rule as written (paper.h).
 *
 * The delta-V engine always runs (it measures the pulse for the record in both modes). Latency:
 * the decision is taken on the epoch the threshold is crossed; nothing here waits for the
 * wavelet de-noiser, the input is this epoch's calibrated sample.
 */
#ifndef IBB_DETECTOR_H
#define IBB_DETECTOR_H

#include <stdbool.h>
#include <stdint.h>

#include "collision/deltav.h"
#include "collision/paper.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { DETECTOR_DELTA_V = 0, DETECTOR_PAPER = 1 } detector_mode_t;

const char *detector_mode_str(detector_mode_t m);                /* "delta_v", "paper" */
int detector_mode_parse(const char *s, detector_mode_t *m);      /* 0 or IBB_EINVAL */

typedef struct detector_config {
    detector_mode_t mode;
    deltav_config_t deltav;      /* the delta-V engine; trigger_kmh 4.5 = the low-speed setting */
    float tier_kmh;              /* 8: events with a smaller maximum delta-V are tier 1 */
    paper_config_t paper;
    float freefall_mps2;         /* 3.0 */
    float freefall_ms;           /* 60 */
    float veto_s;                /* 1.0 */
} detector_config_t;

typedef struct detector_input {
    uint64_t t_us;
    float lin_acc_mps2[3];       /* gravity-compensated, vehicle frame (nav_linear_accel) */
    float specific_force_mps2;   /* |specific force| as measured (1 g at rest), for free fall */
    float yaw_rate_rads;         /* vehicle z rate */
    float speed_mps;             /* navigator speed */
    bool clipped;                /* an accelerometer axis at full scale this epoch */
} detector_input_t;

typedef struct detector_status {
    bool t0_now;                 /* a candidate started this epoch (snapshot the position now) */
    bool triggered_now;          /* the decision: this epoch */
    bool measuring;              /* a pulse is being measured (freeze the gravity estimate) */
} detector_status_t;

typedef struct detector {
    detector_config_t cfg;
    deltav_t *dv;                /* the engine, kept by the caller (detector_init) */
    paper_t paper;
    uint32_t ff_n, ff_count, veto_n, veto_left;
    uint32_t vetoed;             /* triggers suppressed by the free-fall veto */
    uint32_t events, crashes;
    uint64_t last_t0_us;
    bool have_prev;
    bool veto_cur;               /* the delta-V event being measured was vetoed */
} detector_t;

void detector_config_default(detector_config_t *c, float epoch_hz);
/* engine: the delta-V engine, kept by the caller (the app keeps it as app->deltav so the console can
 * re-configure it; the detector holds no copy of its own, 1.2 KB); it is initialised here from
 * c->deltav. IBB_EINVAL for a bad configuration or a NULL engine. */
int detector_init(detector_t *d, const detector_config_t *c, deltav_t *engine);
/* One epoch. Returns 1 when an event is complete (*out filled, out->mode set), 0 otherwise. */
int detector_update(detector_t *d, const detector_input_t *in, detector_status_t *st, deltav_event_t *out);
/* The numbers the detector will give ev (t0_us set) when it reports it next: event_no, crash_no and
 * since_prev_s, nothing counted (the app seals an event in progress with them). */
void detector_number_preview(const detector_t *d, deltav_event_t *ev);

#ifdef __cplusplus
}
#endif
#endif
