/*
 * u-blox 7 receiver: NMEA sentences (drivers/nmea.h) grouped into one fix per navigation epoch,
 * plus the UBX configuration frames (drivers/ubx.h) of the start-up sequence.
 */
#ifndef IBB_DRIVERS_UBLOX_H
#define IBB_DRIVERS_UBLOX_H

#include <stdbool.h>
#include <stdint.h>

#include "drivers/nmea.h"
#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One receiver epoch, assembled from GGA (+ RMC/VTG, GST, GSA of the same UTC time). */
typedef struct gnss_fix {
    uint64_t t_us;            /* device clock when the epoch's last sentence arrived */
    nmea_time_t utc_time;
    nmea_date_t utc_date;
    uint8_t fix_quality;      /* GGA quality; 0 = no fix */
    uint8_t num_sv;
    int32_t lat_e7, lon_e7;
    int32_t alt_msl_mm;
    int32_t geoid_sep_mm;
    bool hdop_valid;
    float hdop;
    bool vel_valid;
    float speed_mps, course_deg;
    bool gst_valid;
    float sigma_lat_m, sigma_lon_m, sigma_alt_m;
} gnss_fix_t;

typedef struct ublox {
    const hal_uart_t *uart;
    nmea_parser_t nmea;
    gnss_fix_t pending;
    bool have_pending;
    uint32_t fixes, sentences, rejected;
} ublox_t;

void ublox_init(ublox_t *dev, const hal_uart_t *uart);
/* Drain the UART (non-blocking). Returns 1 when a complete fix was written to *out,
 * 0 when none is complete yet, negative on a UART error. now_us stamps the fix. */
int ublox_poll(ublox_t *dev, uint64_t now_us, gnss_fix_t *out);
/* Feed bytes directly (for tools and tests); same return as ublox_poll for the last fix. */
int ublox_feed(ublox_t *dev, const uint8_t *bytes, size_t n, uint64_t now_us, gnss_fix_t *out);

#ifdef __cplusplus
}
#endif
#endif
