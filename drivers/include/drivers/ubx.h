/*
 * u-blox UBX protocol: frame builder (8-bit Fletcher checksum over class..payload, as gpsd's
 * driver_ubx.c computes it), the configuration messages of the start-up sequence, a streaming
 * frame parser for the receiver's byte stream (NMEA and UBX mixed), ACK-ACK / ACK-NAK and the
 * 7-series NAV-PVT payload (84 bytes; M8 and later send 92 and are accepted too).
 */
#ifndef IBB_DRIVERS_UBX_H
#define IBB_DRIVERS_UBX_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define UBX_SYNC1 0xB5u
#define UBX_SYNC2 0x62u
#define UBX_OVERHEAD 8u            /* sync 2, class, id, length 2, checksum 2 */
#define UBX_MAX_PAYLOAD 512u       /* larger frames are dropped (counted in oversize) */

#define UBX_CLASS_NAV 0x01u
#define UBX_CLASS_ACK 0x05u
#define UBX_CLASS_CFG 0x06u
#define UBX_CLASS_NMEA 0xF0u
#define UBX_ID_ACK_NAK 0x00u
#define UBX_ID_ACK_ACK 0x01u
#define UBX_ID_CFG_PRT 0x00u
#define UBX_ID_CFG_MSG 0x01u
#define UBX_ID_CFG_RATE 0x08u
#define UBX_ID_NAV_PVT 0x07u
#define UBX_NAV_PVT_LEN_7 84u
#define UBX_NAV_PVT_LEN_8 92u

/* protocol masks of CFG-PRT */
#define UBX_PROTO_UBX 0x0001u
#define UBX_PROTO_NMEA 0x0002u

/* NMEA message ids (class 0xF0) for CFG-MSG */
#define UBX_NMEA_GGA 0x00u
#define UBX_NMEA_GLL 0x01u
#define UBX_NMEA_GSA 0x02u
#define UBX_NMEA_GSV 0x03u
#define UBX_NMEA_RMC 0x04u
#define UBX_NMEA_VTG 0x05u
#define UBX_NMEA_GST 0x07u
#define UBX_NMEA_ZDA 0x08u

/* Fletcher-8 over data[0..len): ck[0] = CK_A, ck[1] = CK_B. */
void ubx_checksum(const uint8_t *data, size_t len, uint8_t ck[2]);
/* Build a frame into out (capacity cap). Returns the frame length, IBB_ENOSPC or IBB_EINVAL. */
int ubx_build(uint8_t *out, size_t cap, uint8_t cls, uint8_t id, const uint8_t *payload, uint16_t len);
/* CFG-RATE: measurement period (ms), navigation rate (cycles), time reference (0 UTC, 1 GPS). */
int ubx_build_cfg_rate(uint8_t *out, size_t cap, uint16_t meas_ms, uint16_t nav_rate, uint16_t time_ref);
/* CFG-PRT for a UART port (1 = UART1): 8N1 at baud, the given input/output protocol masks. */
int ubx_build_cfg_prt_uart(uint8_t *out, size_t cap, uint8_t port, uint32_t baud, uint16_t in_proto,
                           uint16_t out_proto);
/* CFG-MSG, 3-byte form: output rate of message (cls, id) on the current port (0 = off). */
int ubx_build_cfg_msg(uint8_t *out, size_t cap, uint8_t cls, uint8_t id, uint8_t rate);

typedef enum { UBX_S_SYNC1 = 0, UBX_S_SYNC2, UBX_S_CLASS, UBX_S_ID, UBX_S_LEN1, UBX_S_LEN2, UBX_S_PAYLOAD,
               UBX_S_CK_A, UBX_S_CK_B } ubx_state_t;

typedef struct ubx_parser {
    ubx_state_t state;
    uint8_t cls, id;
    uint16_t len, idx;
    uint8_t ck_a, ck_b;  /* running checksum */
    uint8_t rx_ck_a;
    uint8_t payload[UBX_MAX_PAYLOAD];
    uint32_t frames, bad_checksum, oversize;
} ubx_parser_t;

/* ubx_feed return values besides 0 (consumed, frame not complete) and IBB_EBADMSG (a frame with a
 * bad checksum or an impossible length was dropped; the byte was consumed): */
#define UBX_FRAME 1      /* a complete frame: p->cls, p->id, p->len, p->payload */
#define UBX_NOT_MINE 2   /* the byte is not part of a UBX frame: give it to the NMEA parser */

void ubx_parser_init(ubx_parser_t *p);
int ubx_feed(ubx_parser_t *p, uint8_t byte);
/* True between a complete sync pair and the end of the frame. */
bool ubx_in_frame(const ubx_parser_t *p);

/* ACK-ACK / ACK-NAK: returns 1 for ACK, 0 for NAK (acknowledged class/id in *cls, *id), or
 * IBB_EINVAL if the frame is not a well-formed ACK message. */
int ubx_decode_ack(uint8_t cls, uint8_t id, const uint8_t *payload, uint16_t len, uint8_t *ack_cls,
                   uint8_t *ack_id);

typedef struct ubx_nav_pvt {
    uint32_t itow_ms;
    uint16_t year;
    uint8_t month, day, hour, min, sec;
    uint8_t valid;        /* bit0 validDate, bit1 validTime, bit2 fullyResolved */
    uint32_t t_acc_ns;
    int32_t nano_ns;
    uint8_t fix_type;     /* 0 none, 1 DR, 2 2D, 3 3D, 4 GNSS+DR, 5 time only */
    uint8_t flags;        /* bit0 gnssFixOK */
    uint8_t num_sv;
    int32_t lon_e7, lat_e7;
    int32_t height_mm, hmsl_mm;
    uint32_t h_acc_mm, v_acc_mm;
    int32_t vel_n_mms, vel_e_mms, vel_d_mms;
    int32_t g_speed_mms;
    int32_t head_mot_e5;  /* heading of motion, 1e-5 deg */
    uint32_t s_acc_mms;
    uint32_t head_acc_e5;
    uint16_t pdop_e2;     /* 0.01 */
} ubx_nav_pvt_t;

/* Decode a NAV-PVT payload (len 84 on the 7-series, 92 on M8+). IBB_EINVAL on another length. */
int ubx_decode_nav_pvt(const uint8_t *payload, uint16_t len, ubx_nav_pvt_t *out);

#ifdef __cplusplus
}
#endif
#endif
