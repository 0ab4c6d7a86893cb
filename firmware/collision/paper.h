/*
 * The paper's low-speed accident rule (Navidi and Landry 2017, section 3.3 and Figure 9), as written:
 *   step 1: the norm of the (gravity-compensated) acceleration in three axes exceeds 3.7 m/s^2;
 *   step 2: the vehicle curvature beta = V/R, "the gyroscope value of the z axis divided by the speed",
 *           exceeds 15.
 *
 * Unit of the second threshold. Section 3.3 says "15 1/m", section 4.3.1 says "15 deg". Read in SI
 * (rad/s over m/s = 1/m), 15 1/m is a 6.7 cm turning radius: the rule could never fire at any speed
 * the paper drove. Read as an angle alone it has no speed in it, contradicting eq. 27. The reading
 * that satisfies both sentences and eq. 27 is degrees per metre: the z gyro in deg/s divided by the
 * speed in m/s, threshold 15 deg/m (heading change per metre travelled). That is what this module
 * implements (docs/collision.md has the discussion and the measured consequences).
 *
 * Two details the text leaves open, chosen here and documented:
 *   - the order of the flowchart: step 2 is checked on the epoch of step 1 and during the following
 *     confirm_ms (the paper: curvature shows "the movement of the vehicle after big acceleration");
 *   - the division by a speed near zero: the speed is floored at min_speed_mps (0.5 m/s).
 * After a detection the rule is silent for refractory_s.
 */
#ifndef IBB_PAPER_H
#define IBB_PAPER_H

#include <stdbool.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct paper_config {
    float epoch_hz;
    float accel_mps2;       /* 3.7 */
    float curvature_dpm;    /* 15 deg/m */
    float confirm_ms;       /* 500: window for step 2 after step 1 (0: same epoch only) */
    float min_speed_mps;    /* 0.5: floor of the divisor */
    float refractory_s;     /* 2 */
} paper_config_t;

typedef struct paper {
    paper_config_t cfg;
    uint32_t confirm_n, refractory_n;
    uint32_t armed_left;    /* epochs left to confirm step 2 */
    uint32_t quiet_left;    /* refractory epochs left */
    uint64_t step1_us;      /* time of the last step 1 */
    float last_accel_mps2;  /* for traces */
    float last_curvature_dpm;
} paper_t;

void paper_config_default(paper_config_t *c, float epoch_hz);
int paper_init(paper_t *p, const paper_config_t *c);
/* Curvature in deg/m from the z rate (rad/s) and the speed (m/s), the speed floored. */
float paper_curvature_dpm(float yaw_rate_rads, float speed_mps, float min_speed_mps);
/* One epoch. accel: gravity-compensated, vehicle frame, m/s^2. Returns 1 on a detection and sets
 * *step1_us to the time of the acceleration step that started it; 0 otherwise. */
int paper_update(paper_t *p, uint64_t t_us, const float accel_mps2[3], float yaw_rate_rads, float speed_mps,
                 uint64_t *step1_us);

#ifdef __cplusplus
}
#endif
#endif
