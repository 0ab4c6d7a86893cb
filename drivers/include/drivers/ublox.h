/*
 * u-blox 7 receiver: NMEA sentences (drivers/nmea.h) grouped into one fix per navigation epoch,
 * plus the UBX configuration frames (drivers/ubx.h) of the start-up sequence.
 */
#ifndef IBB_DRIVERS_UBLOX_H
#define IBB_DRIVERS_UBLOX_H

#include <stdbool.h>
#include <stdint.h>

#include "drivers/nmea.h"
#include "drivers/ubx.h"
#include "hal/hal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The open epoch is closed once the line has been quiet this long (no byte): a receiver sends an
 * epoch's sentences back to back (at 9600 baud the longest sentence takes 85 ms), so a quiet line
 * means the rest of the epoch was lost; the fix is then taken at once instead of when the next
 * second's first sentence comes (which made it 1 s older than its t_us said). */
#define UBLOX_QUIET_CLOSE_US 120000u
/* GGA and RMC of one epoch carry the same position: more than this apart (1e-7 deg, about 1.1 m
 * of latitude) and one of them is corrupt: the epoch is not emitted. */
#define UBLOX_POS_AGREE_E7 100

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
    bool pos_valid;           /* lat/lon present (GGA, or RMC when the epoch had no GGA position) */
    bool alt_valid;
    bool course_valid;        /* course_deg present (empty when stationary); vel_valid = speed */
    uint8_t sentences;        /* UBLOX_S_* bits of the sentences grouped into this fix */
    uint32_t burst_us;        /* from the first byte of the epoch's output to t_us (transmission of its
                               * sentences, from the learnt byte time); 0 = unknown (see ublox.c) */
} gnss_fix_t;

/* Sentence bits (gnss_fix_t.sentences, ublox_t.expect). */
#define UBLOX_S_GGA 0x01u
#define UBLOX_S_RMC 0x02u
#define UBLOX_S_VTG 0x04u
#define UBLOX_S_GST 0x08u
#define UBLOX_S_GLL 0x10u
#define UBLOX_S_ZDA 0x20u

/* Start-up configuration (UBX), run as a state machine by ublox_poll()/ublox_feed(). */
typedef struct ublox_msg_rate { uint8_t cls, id, rate; } ublox_msg_rate_t;
#define UBLOX_MAX_CFG_MSGS 8

typedef struct ublox_config {
    uint32_t baud_from;       /* baud the receiver listens at now (u-blox default 9600) */
    uint32_t baud;            /* baud to switch to (CFG-PRT UART1, UBX+NMEA); 0 = no switch */
    uint16_t meas_rate_ms;    /* CFG-RATE measRate (200 = 5 Hz); 0 = leave the rate */
    uint8_t n_msgs;
    ublox_msg_rate_t msgs[UBLOX_MAX_CFG_MSGS]; /* CFG-MSG steps, in order */
    uint32_t ack_timeout_us;  /* per attempt */
    uint8_t attempts;         /* per step (>= 1) */
} ublox_config_t;

typedef enum {
    UBLOX_CFG_IDLE = 0, UBLOX_CFG_PRT_OLD, UBLOX_CFG_PRT_NEW, UBLOX_CFG_RATE, UBLOX_CFG_MSG,
    UBLOX_CFG_DONE, UBLOX_CFG_FAILED
} ublox_cfg_state_t;

typedef struct ublox {
    const hal_uart_t *uart;
    nmea_parser_t nmea;
    gnss_fix_t pending;
    bool have_pending;
    uint32_t fixes, sentences, rejected;
    /* epoch grouping (see ublox.c) */
    uint8_t expect;           /* UBLOX_S_* set that completes an epoch, learned; 0 = not yet */
    bool have_last;
    nmea_time_t last_time;    /* UTC time of the last emitted fix */
    uint32_t incomplete;      /* epochs emitted before all expected sentences came (lost ones) */
    uint32_t dropped;         /* epochs without GGA, not emitted */
    uint32_t inconsistent;    /* epochs whose GGA and RMC disagree (position or speed): not emitted */
    uint32_t orphans;         /* VTG sentences not attached (their epoch's RMC was lost) */
    uint64_t last_rx_us;      /* device time of the last byte fed (the quiet-line close) */
    bool pending_bad;         /* the open epoch failed a cross-check */
    bool chain;               /* the last sentence event was a sentence merged into the open epoch */
    bool vtg_before_gga;      /* learned: VTG comes before GGA in an epoch (RMC,VTG,GGA order) */
    bool vtg_held;            /* an orphan VTG waiting for the GGA right after it (see ublox.c) */
    bool vtg_held_course_valid;
    float vtg_held_speed_mps, vtg_held_course_deg;
    bool rmc_pos_valid;       /* the open epoch's RMC position, for the GGA/RMC cross-check */
    int32_t rmc_lat_e7, rmc_lon_e7;
    /* the epoch's output burst on the UART (gnss_fix_t.burst_us) */
    uint16_t rx_bytes;        /* bytes received since the last complete sentence */
    uint16_t burst_first_len; /* bytes up to the end of the open epoch's first sentence */
    uint16_t burst_bytes;     /* bytes after it so far, */
    uint16_t burst_merged;    /* ... up to the end of the last sentence merged into the epoch */
    uint64_t burst_first_us;  /* when the open epoch's first sentence was complete */
    float us_per_byte;        /* learnt UART byte time (0 = not yet) */
    /* UBX side of the stream */
    ubx_parser_t ubx;
    uint32_t ubx_frames, ubx_errors;
    /* configuration state machine */
    ublox_config_t cfg;
    ublox_cfg_state_t cfg_state;
    int cfg_result;           /* IBB_EBUSY while running, 0 done, IBB_ETIMEDOUT / IBB_ENAK / ... */
    uint8_t cfg_msg_idx, cfg_attempt;
    uint8_t wait_cls, wait_id; /* the CFG message whose ACK is awaited */
    bool waiting_ack;
    uint64_t deadline_us;
    uint8_t tx[32];
    uint8_t tx_len, tx_off;   /* frame being written (a UART may accept it in parts) */
    uint8_t failed_cls, failed_id;
} ublox_t;

void ublox_init(ublox_t *dev, const hal_uart_t *uart);
/* Drain the UART (non-blocking). Returns 1 when a complete fix was written to *out,
 * 0 when none is complete yet, negative on a UART error. now_us stamps the fix. */
int ublox_poll(ublox_t *dev, uint64_t now_us, gnss_fix_t *out);
/* Feed bytes directly (for tools and tests); same return as ublox_poll for the last fix.
 * ublox_feed(dev, NULL, 0, now_us, out) only advances the configuration state machine (its ACK
 * timeouts): a caller that reads the UART itself should call it every epoch, bytes or not. */
int ublox_feed(ublox_t *dev, const uint8_t *bytes, size_t n, uint64_t now_us, gnss_fix_t *out);

/* Defaults: 9600 -> 115200 baud, 5 Hz (200 ms), GST on, GSV and GLL off; 1 s per attempt, 3 attempts. */
void ublox_config_default(ublox_config_t *cfg);
/* Start the UBX start-up sequence: CFG-PRT (baud switch), CFG-RATE, then each CFG-MSG, each waiting
 * for its ACK-ACK. Nothing blocks: the steps advance in ublox_poll()/ublox_feed(), NMEA fixes keep
 * flowing meanwhile. Returns IBB_EINVAL for a bad configuration, else IBB_OK. */
int ublox_configure_start(ublox_t *dev, const ublox_config_t *cfg, uint64_t now_us);
/* IBB_EBUSY while running, IBB_OK when every step was acknowledged, IBB_ENAK (a step got ACK-NAK:
 * failed_cls/failed_id name it), IBB_ETIMEDOUT (no ACK after all attempts), or a UART error;
 * IBB_ENOENT if never started. */
int ublox_configure_status(const ublox_t *dev);

#ifdef __cplusplus
}
#endif
#endif
