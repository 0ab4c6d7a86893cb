/*
 * UBX frames: builder, streaming parser, ACK and NAV-PVT decoding (see drivers/ubx.h).
 * Frame layout and checksum as in gpsd's driver_ubx.c and the u-blox 7 protocol description:
 * B5 62 | class | id | length (u16 LE) | payload | CK_A CK_B, Fletcher-8 over class..payload.
 */
#include "drivers/ubx.h"

#include <string.h>

#include "hal/err.h"

void ubx_checksum(const uint8_t *data, size_t len, uint8_t ck[2])
{
    uint8_t a = 0, b = 0;
    for (size_t i = 0; i < len; i++) {
        a = (uint8_t)(a + data[i]);
        b = (uint8_t)(b + a);
    }
    ck[0] = a;
    ck[1] = b;
}

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)((unsigned)p[0] | ((unsigned)p[1] << 8));
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static int32_t get_i32(const uint8_t *p)
{
    return (int32_t)get_u32(p);
}

int ubx_build(uint8_t *out, size_t cap, uint8_t cls, uint8_t id, const uint8_t *payload, uint16_t len)
{
    if (!out || (len && !payload)) return IBB_EINVAL;
    if (cap < (size_t)len + UBX_OVERHEAD) return IBB_ENOSPC;
    out[0] = UBX_SYNC1;
    out[1] = UBX_SYNC2;
    out[2] = cls;
    out[3] = id;
    put_u16(&out[4], len);
    if (len) memmove(&out[6], payload, len);
    ubx_checksum(&out[2], (size_t)len + 4u, &out[6 + len]);
    return (int)(len + UBX_OVERHEAD);
}

int ubx_build_cfg_rate(uint8_t *out, size_t cap, uint16_t meas_ms, uint16_t nav_rate, uint16_t time_ref)
{
    if (meas_ms == 0 || nav_rate == 0 || time_ref > 1u) return IBB_EINVAL;
    uint8_t p[6];
    put_u16(&p[0], meas_ms);
    put_u16(&p[2], nav_rate);
    put_u16(&p[4], time_ref);
    return ubx_build(out, cap, UBX_CLASS_CFG, UBX_ID_CFG_RATE, p, sizeof p);
}

int ubx_build_cfg_prt_uart(uint8_t *out, size_t cap, uint8_t port, uint32_t baud, uint16_t in_proto,
                           uint16_t out_proto)
{
    if (port != 1u && port != 2u) return IBB_EINVAL;
    if (baud < 4800u || baud > 921600u) return IBB_EINVAL;
    uint8_t p[20];
    memset(p, 0, sizeof p);
    p[0] = port;                 /* portID; reserved0 = 0; txReady = 0 (off) */
    put_u32(&p[4], 0x000008D0u); /* mode: charLen 8 bit (0xC0), no parity (0x800), 1 stop, bit 4 set */
    put_u32(&p[8], baud);
    put_u16(&p[12], in_proto);
    put_u16(&p[14], out_proto);
    /* flags = 0, reserved5 = 0 */
    return ubx_build(out, cap, UBX_CLASS_CFG, UBX_ID_CFG_PRT, p, sizeof p);
}

int ubx_build_cfg_msg(uint8_t *out, size_t cap, uint8_t cls, uint8_t id, uint8_t rate)
{
    const uint8_t p[3] = { cls, id, rate };
    return ubx_build(out, cap, UBX_CLASS_CFG, UBX_ID_CFG_MSG, p, sizeof p);
}

/* ------------------------------------------------------------------ streaming parser ---- */

void ubx_parser_init(ubx_parser_t *p)
{
    memset(p, 0, sizeof *p);
    p->state = UBX_S_SYNC1;
}

bool ubx_in_frame(const ubx_parser_t *p)
{
    return p->state != UBX_S_SYNC1 && p->state != UBX_S_SYNC2;
}

__attribute__((noinline)) static void ck_add(ubx_parser_t *p, uint8_t b)
{
    p->ck_a = (uint8_t)(p->ck_a + b);
    p->ck_b = (uint8_t)(p->ck_b + p->ck_a);
}

int ubx_feed(ubx_parser_t *p, uint8_t b)
{
    switch (p->state) {
    case UBX_S_SYNC1:
        if (b != UBX_SYNC1) return UBX_NOT_MINE;
        p->state = UBX_S_SYNC2;
        return 0;
    case UBX_S_SYNC2:
        if (b == UBX_SYNC2) {
            p->state = UBX_S_CLASS;
            p->ck_a = p->ck_b = 0;
            return 0;
        }
        /* a lone 0xB5 is dropped; this byte may start another frame or a sentence */
        if (b == UBX_SYNC1) return 0; /* stay in UBX_S_SYNC2 */
        p->state = UBX_S_SYNC1;
        return UBX_NOT_MINE;
    case UBX_S_CLASS:
        p->cls = b;
        ck_add(p, b);
        p->state = UBX_S_ID;
        return 0;
    case UBX_S_ID:
        p->id = b;
        ck_add(p, b);
        p->state = UBX_S_LEN1;
        return 0;
    case UBX_S_LEN1:
        p->len = b;
        ck_add(p, b);
        p->state = UBX_S_LEN2;
        return 0;
    case UBX_S_LEN2:
        p->len = (uint16_t)(p->len | ((uint16_t)b << 8));
        ck_add(p, b);
        p->idx = 0;
        if (p->len > UBX_MAX_PAYLOAD) {
            /* Either a frame larger than any this firmware uses or a corrupted length: resync at
             * once rather than swallow up to 64 KiB of the stream. */
            p->oversize++;
            p->state = UBX_S_SYNC1;
            return IBB_EBADMSG;
        }
        p->state = p->len ? UBX_S_PAYLOAD : UBX_S_CK_A;
        return 0;
    case UBX_S_PAYLOAD:
        p->payload[p->idx++] = b;
        ck_add(p, b);
        if (p->idx == p->len) p->state = UBX_S_CK_A;
        return 0;
    case UBX_S_CK_A:
        p->rx_ck_a = b;
        p->state = UBX_S_CK_B;
        return 0;
    case UBX_S_CK_B:
    default:
        p->state = UBX_S_SYNC1;
        if (p->rx_ck_a != p->ck_a || b != p->ck_b) {
            p->bad_checksum++;
            return IBB_EBADMSG;
        }
        p->frames++;
        return UBX_FRAME;
    }
}

/* ------------------------------------------------------------------------- messages ---- */

int ubx_decode_ack(uint8_t cls, uint8_t id, const uint8_t *payload, uint16_t len, uint8_t *ack_cls,
                   uint8_t *ack_id)
{
    if (cls != UBX_CLASS_ACK || (id != UBX_ID_ACK_ACK && id != UBX_ID_ACK_NAK) || len != 2u || !payload)
        return IBB_EINVAL;
    if (ack_cls) *ack_cls = payload[0];
    if (ack_id) *ack_id = payload[1];
    return id == UBX_ID_ACK_ACK ? 1 : 0;
}

int ubx_decode_nav_pvt(const uint8_t *p, uint16_t len, ubx_nav_pvt_t *o)
{
    if (!p || !o || (len != UBX_NAV_PVT_LEN_7 && len != UBX_NAV_PVT_LEN_8)) return IBB_EINVAL;
    o->itow_ms = get_u32(&p[0]);
    o->year = get_u16(&p[4]);
    o->month = p[6];
    o->day = p[7];
    o->hour = p[8];
    o->min = p[9];
    o->sec = p[10];
    o->valid = p[11];
    o->t_acc_ns = get_u32(&p[12]);
    o->nano_ns = get_i32(&p[16]);
    o->fix_type = p[20];
    o->flags = p[21];
    /* p[22]: reserved on the 7-series (flags2 on M8) */
    o->num_sv = p[23];
    o->lon_e7 = get_i32(&p[24]);
    o->lat_e7 = get_i32(&p[28]);
    o->height_mm = get_i32(&p[32]);
    o->hmsl_mm = get_i32(&p[36]);
    o->h_acc_mm = get_u32(&p[40]);
    o->v_acc_mm = get_u32(&p[44]);
    o->vel_n_mms = get_i32(&p[48]);
    o->vel_e_mms = get_i32(&p[52]);
    o->vel_d_mms = get_i32(&p[56]);
    o->g_speed_mms = get_i32(&p[60]);
    o->head_mot_e5 = get_i32(&p[64]);
    o->s_acc_mms = get_u32(&p[68]);
    o->head_acc_e5 = get_u32(&p[72]);
    o->pdop_e2 = get_u16(&p[76]);
    /* p[78..83] reserved; M8: headVeh, magDec, magAcc at 84..91 (not used) */
    return IBB_OK;
}
