/*
 * u-blox receiver: byte-stream demux (UBX frames vs NMEA sentences), grouping of NMEA sentences
 * into one fix per navigation epoch, and the UBX start-up configuration as a state machine.
 *
 * Demux: every byte goes to the UBX frame parser first; a byte that is not part of a UBX frame
 * (ubx_feed() == UBX_NOT_MINE) goes to the NMEA parser. A UBX frame that starts while a sentence
 * is in progress aborts that sentence (it cannot be completed correctly any more).
 *
 * Epoch grouping rule. The sentences that carry an epoch's data are GGA (position, quality,
 * altitude), RMC (date, speed, course), VTG (speed, course; no time field), GST (error
 * estimates); GLL and ZDA are merged when they come but never wait for. They belong to the same
 * epoch while their UTC time is the same. A fix is emitted
 *   (1) as soon as the epoch holds every sentence type that the previous epoch held ("expect",
 *       learned from the stream; a sentence that arrives after its epoch was emitted, with the
 *       same time, is added to expect, so GGA,RMC,GST receivers wait for GST from the 2nd epoch);
 *   (2) before anything was learned (first epoch): on GGA once RMC has been seen for that time,
 *       or on RMC / GST arriving after GGA;
 *   (3) when a sentence of a NEW time arrives, or a second sentence of a type already in the epoch
 *       (receivers without time before their first fix): the open epoch is emitted as it is
 *       (counted in `incomplete`), and expect becomes what that epoch had.
 *   (4) when the line has been quiet for UBLOX_QUIET_CLOSE_US (checked on every ublox_feed call,
 *       bytes or not): the rest of the epoch was lost (counted in `incomplete`; expect is kept,
 *       the receiver still sends those sentences).
 * An epoch without GGA is never emitted (counted in `dropped`). A GGA with quality 0 IS emitted
 * (fix_quality 0): the navigator learns the receiver is alive but has no fix.
 * Lost sentences (a damaged line is rejected whole) must not mix epochs: every sentence with a
 * time joins only the epoch of that time; VTG, which has no time, joins the open epoch only when
 * the sentence just before it in the stream (nothing rejected in between) was one of that epoch,
 * else it is an orphan: a VTG whose RMC was lost would otherwise give the previous epoch this
 * epoch's speed. When the stream's order puts VTG before GGA (learned: RMC,VTG,GGA of u-blox), an
 * orphan VTG immediately followed (nothing rejected in between) by the GGA of a new time is that
 * GGA's epoch's, and joins it; any other orphan is counted and dropped. An epoch whose GGA and RMC positions disagree by more than
 * UBLOX_POS_AGREE_E7, or whose RMC and VTG speeds disagree, is corrupt (a checksum that two flips
 * of one bit kept valid): counted in `inconsistent`, not emitted.
 * t_us is the device time at which the epoch's last sentence arrived.
 * For the RMC,VTG,GGA,GSA,GSV,GLL order of the captures the fix is emitted on the GGA; for the
 * GGA,RMC,GST order, on the RMC in the first epoch and on the GST after that.
 */
#include "drivers/ublox.h"

#include <stddef.h>
#include <string.h>

#define GATE_TYPES (UBLOX_S_GGA | UBLOX_S_RMC | UBLOX_S_VTG | UBLOX_S_GST)
#define POLL_MAX_BYTES 2048u   /* bound on the bytes drained per poll (115200 baud: ~58 per 5 ms) */
#define BAUD_SETTLE_US 100000u /* after CFG-PRT at the old baud: its 28 bytes take 29 ms at 9600 */
#define UBLOX_BURST_MIN_BYTES 32u      /* a burst shorter than this does not teach the byte time */
#define UBLOX_BURST_MAX_US 900000u     /* nor one spread over most of a 1 Hz period (a stall) */
#define UBLOX_BYTE_TIME_GAIN 0.125f    /* byte time average over ~8 epochs */

/* ------------------------------------------------------------------ epoch grouping ---- */

static uint8_t type_bit(nmea_type_t t)
{
    switch (t) {
    case NMEA_GGA: return UBLOX_S_GGA;
    case NMEA_RMC: return UBLOX_S_RMC;
    case NMEA_VTG: return UBLOX_S_VTG;
    case NMEA_GST: return UBLOX_S_GST;
    case NMEA_GLL: return UBLOX_S_GLL;
    case NMEA_ZDA: return UBLOX_S_ZDA;
    default: return 0;
    }
}

__attribute__((noinline)) static bool time_eq(const nmea_time_t *a, const nmea_time_t *b)
{
    return a->valid && b->valid && a->hour == b->hour && a->min == b->min && a->sec == b->sec && a->ms == b->ms;
}

static bool epoch_complete(const ublox_t *dev)
{
    uint8_t have = dev->pending.sentences;
    if (!(have & UBLOX_S_GGA)) return false;
    if (dev->expect) return (have & dev->expect) == dev->expect;
    return (have & (UBLOX_S_RMC | UBLOX_S_GST)) != 0;
}

/* The output burst of the epoch being closed. The receiver sends an epoch's sentences back to
 * back, so the time between the arrival of its first sentence and of the last one merged is the
 * transmission of the bytes in between: that learns the byte time (whatever the baud), and the
 * first sentence's own bytes at that rate complete the burst. Arrivals are seen at poll times
 * (an epoch, 5 ms): the byte time is averaged over epochs. An epoch whose sentences all arrived in
 * one read (an imported log writes each fix as one UART record) teaches nothing; without a byte
 * time the burst is unknown (0) and the navigator takes its configured mean latency. */
static uint32_t burst_estimate_us(ublox_t *dev, uint64_t last_us)
{
    const uint64_t span_us = last_us > dev->burst_first_us ? last_us - dev->burst_first_us : 0u;
    if (dev->burst_merged >= UBLOX_BURST_MIN_BYTES && span_us > 0u && span_us < UBLOX_BURST_MAX_US) {
        const float r = (float)span_us / (float)dev->burst_merged;
        dev->us_per_byte = dev->us_per_byte > 0.0f ? dev->us_per_byte + UBLOX_BYTE_TIME_GAIN * (r - dev->us_per_byte) : r;
    }
    if (!(dev->us_per_byte > 0.0f)) return 0u;
    return (uint32_t)span_us + (uint32_t)((float)dev->burst_first_len * dev->us_per_byte + 0.5f);
}

/* Close the open epoch. Returns 1 when a fix was written to *out. A quiet-line close (quiet) does
 * not teach `expect`: the missing sentences were lost, the receiver still sends them. */
static int close_epoch_why(ublox_t *dev, gnss_fix_t *out, bool quiet)
{
    if (!dev->have_pending) return 0;
    dev->have_pending = false;
    dev->chain = false;
    const gnss_fix_t *f = &dev->pending;
    if (!(f->sentences & UBLOX_S_GGA)) { /* not a fix; and teaches nothing about the epoch */
        dev->dropped++;
        return 0;
    }
    if (dev->pending_bad) {
        dev->inconsistent++;
        return 0;
    }
    if (!epoch_complete(dev)) dev->incomplete++;
    if (!quiet || !dev->expect) dev->expect = (uint8_t)(f->sentences & GATE_TYPES);
    dev->last_time = f->utc_time;
    dev->have_last = true;
    dev->fixes++;
    const uint32_t burst_us = burst_estimate_us(dev, f->t_us); /* learns the byte time: every epoch */
    if (out) {
        *out = *f;
        out->burst_us = burst_us;
    }
    return 1;
}

static int close_epoch(ublox_t *dev, gnss_fix_t *out)
{
    return close_epoch_why(dev, out, false);
}

__attribute__((noinline)) static int32_t abs_diff_e7(int32_t a, int32_t b)
{
    const int64_t d = (int64_t)a - (int64_t)b;
    return d < 0 ? (d < -INT32_MAX ? INT32_MAX : (int32_t)-d) : (d > INT32_MAX ? INT32_MAX : (int32_t)d);
}

/* The cross-checks between the sentences of one epoch (see the rule above). */
static void cross_check(ublox_t *dev, const nmea_sentence_t *s)
{
    const gnss_fix_t *f = &dev->pending;
    if (s->type == NMEA_RMC && s->pos_valid) {
        dev->rmc_pos_valid = true;
        dev->rmc_lat_e7 = s->lat_e7;
        dev->rmc_lon_e7 = s->lon_e7;
    }
    const bool gga_pos = (f->sentences & UBLOX_S_GGA) && f->pos_valid;
    if (gga_pos && dev->rmc_pos_valid &&
        (abs_diff_e7(f->lat_e7, dev->rmc_lat_e7) > UBLOX_POS_AGREE_E7 ||
         abs_diff_e7(f->lon_e7, dev->rmc_lon_e7) > UBLOX_POS_AGREE_E7))
        dev->pending_bad = true;
    /* RMC and VTG print the same speed over ground in knots (3 decimals): 0.01 m/s apart at most */
    if (s->type == NMEA_VTG && s->speed_valid && f->vel_valid) {
        const float d = s->speed_mps - f->speed_mps;
        if (d > 0.01f || d < -0.01f) dev->pending_bad = true;
    }
}

#define GGA_BLOCK (offsetof(gnss_fix_t, hdop) + sizeof(float) - offsetof(gnss_fix_t, fix_quality))
#define SAME_AT(m)                                                                                                     \
    (offsetof(gnss_fix_t, m) - offsetof(gnss_fix_t, fix_quality) ==                                                    \
     offsetof(nmea_sentence_t, m) - offsetof(nmea_sentence_t, fix_quality))
_Static_assert(SAME_AT(num_sv) && SAME_AT(lat_e7) && SAME_AT(lon_e7) && SAME_AT(alt_msl_mm) && SAME_AT(geoid_sep_mm) &&
                   SAME_AT(hdop_valid) && SAME_AT(hdop),
               "gnss_fix_t and nmea_sentence_t: fix_quality .. hdop must have the same layout");

static void merge(gnss_fix_t *f, const nmea_sentence_t *s)
{
    switch (s->type) {
    case NMEA_GGA: /* fix_quality .. hdop: the same layout in both (asserted above) */
        memcpy(&f->fix_quality, &s->fix_quality, GGA_BLOCK);
        f->pos_valid = s->pos_valid;
        f->alt_valid = s->alt_valid;
        break;
    case NMEA_RMC:
        if (s->date.valid) f->utc_date = s->date;
        if (!(f->sentences & UBLOX_S_GGA) && s->pos_valid) { /* GGA, when it comes, overrides */
            f->pos_valid = true;
            f->lat_e7 = s->lat_e7;
            f->lon_e7 = s->lon_e7;
        }
        /* speed and course as for VTG: */
        /* FALLTHROUGH */
    case NMEA_VTG:
        if (s->speed_valid && !(s->type == NMEA_VTG && f->vel_valid)) {
            f->vel_valid = true;
            f->speed_mps = s->speed_mps;
            f->course_valid = s->course_valid;
            f->course_deg = s->course_valid ? s->course_deg : 0.0f;
        }
        break;
    case NMEA_GST:
        f->gst_valid = s->gst_valid;
        f->sigma_lat_m = s->gst_sigma_lat_m;
        f->sigma_lon_m = s->gst_sigma_lon_m;
        f->sigma_alt_m = s->gst_sigma_alt_m;
        break;
    case NMEA_ZDA:
        if (s->date.valid) f->utc_date = s->date;
        break;
    default: break;
    }
}

/* The stream broke between two sentences (a rejection, a sentence of no epoch, a UBX frame). */
static void break_chain(ublox_t *dev)
{
    dev->chain = false;
    if (dev->vtg_held) dev->orphans++;
    dev->vtg_held = false;
}

/* One accepted sentence. Returns the number of fixes written to *out (0, 1; 2 overwrite). */
static int on_sentence(ublox_t *dev, const nmea_sentence_t *s, uint64_t now_us, gnss_fix_t *out)
{
    const uint8_t bit = type_bit(s->type);
    int got = 0;
    const uint16_t len = dev->rx_bytes;
    dev->rx_bytes = 0;
    if (dev->have_pending) /* saturating: an epoch that never closes must not wrap */
        dev->burst_bytes = (uint16_t)(dev->burst_bytes + len < UINT16_MAX ? dev->burst_bytes + len : UINT16_MAX);
    if (!bit) { /* GSA, GSV, TXT, unknown: nothing the fix carries */
        break_chain(dev);
        return 0;
    }
    const bool has_time = s->type != NMEA_VTG && s->time.valid;

    if (s->type == NMEA_VTG) { /* no time field: belongs to the epoch of the sentence just before it */
        if (!dev->have_pending || (dev->pending.sentences & bit) || !dev->chain) {
            break_chain(dev);
            if (dev->vtg_before_gga && s->speed_valid) { /* may be the next GGA's: hold it */
                dev->vtg_held = true;
                dev->vtg_held_speed_mps = s->speed_mps;
                dev->vtg_held_course_valid = s->course_valid;
                dev->vtg_held_course_deg = s->course_deg;
            } else {
                dev->orphans++;
            }
            return 0;
        }
        dev->vtg_before_gga = !(dev->pending.sentences & UBLOX_S_GGA);
    } else {
        if (dev->have_pending) {
            const gnss_fix_t *p = &dev->pending;
            bool new_time = has_time && p->utc_time.valid && !time_eq(&s->time, &p->utc_time);
            if (new_time || (p->sentences & bit)) got |= close_epoch(dev, out);
        }
        if (!dev->have_pending) {
            if (has_time && dev->have_last && time_eq(&s->time, &dev->last_time)) {
                /* late for an epoch already emitted: wait for this type from now on */
                dev->expect = (uint8_t)(dev->expect | (bit & GATE_TYPES));
                break_chain(dev);
                return got;
            }
            memset(&dev->pending, 0, sizeof dev->pending);
            dev->pending.utc_time = s->time;
            dev->have_pending = true;
            dev->burst_first_us = now_us;
            dev->burst_first_len = len;
            dev->burst_bytes = 0;
            dev->pending_bad = false;
            dev->rmc_pos_valid = false;
            if (dev->vtg_held && s->type == NMEA_GGA) { /* the orphan VTG just before this GGA */
                dev->pending.vel_valid = true;
                dev->pending.speed_mps = dev->vtg_held_speed_mps;
                dev->pending.course_valid = dev->vtg_held_course_valid;
                dev->pending.course_deg = dev->vtg_held_course_valid ? dev->vtg_held_course_deg : 0.0f;
                dev->pending.sentences = UBLOX_S_VTG;
                dev->vtg_held = false;
            }
        }
    }
    break_chain(dev); /* a held VTG not taken by this sentence is dropped */
    if (s->type == NMEA_VTG) cross_check(dev, s); /* before merge: compares with the RMC's speed */
    merge(&dev->pending, s);
    if (s->type != NMEA_VTG) cross_check(dev, s);
    dev->chain = true;
    dev->pending.sentences = (uint8_t)(dev->pending.sentences | bit);
    dev->pending.t_us = now_us;
    dev->burst_merged = dev->burst_bytes;
    if (epoch_complete(dev)) got |= close_epoch(dev, out);
    return got;
}

/* --------------------------------------------------------------- configuration ---- */

void ublox_config_default(ublox_config_t *cfg)
{
    memset(cfg, 0, sizeof *cfg);
    cfg->baud_from = 9600u;
    cfg->baud = 115200u;
    cfg->meas_rate_ms = 200u;
    cfg->msgs[0] = (ublox_msg_rate_t){ UBX_CLASS_NMEA, UBX_NMEA_GST, 1u };
    cfg->msgs[1] = (ublox_msg_rate_t){ UBX_CLASS_NMEA, UBX_NMEA_GSV, 0u };
    cfg->msgs[2] = (ublox_msg_rate_t){ UBX_CLASS_NMEA, UBX_NMEA_GLL, 0u };
    cfg->n_msgs = 3u;
    cfg->ack_timeout_us = 1000000u;
    cfg->attempts = 3u;
}

/* Switch the UART; the learnt byte time belongs to the old baud. */
static int set_baud(ublox_t *dev, uint32_t baud)
{
    dev->us_per_byte = 0.0f;
    return dev->uart->set_baud(dev->uart->ctx, baud);
}

static void cfg_fail(ublox_t *dev, int err)
{
    /* No answer at the new baud: go back to the old one, where the receiver was talking, so the
     * NMEA stream (and the fixes) continue at the old rate. */
    if (dev->cfg_state == UBLOX_CFG_PRT_NEW && dev->cfg.baud_from && dev->uart && dev->uart->set_baud)
        (void)set_baud(dev, dev->cfg.baud_from);
    dev->cfg_state = UBLOX_CFG_FAILED;
    dev->cfg_result = err;
    dev->failed_cls = dev->wait_cls;
    dev->failed_id = dev->wait_id;
    dev->waiting_ack = false;
}

/* Write what is left of the frame being sent (a UART may accept it in parts). */
static int cfg_flush(ublox_t *dev)
{
    if (dev->tx_off >= dev->tx_len) return IBB_OK;
    if (!dev->uart || !dev->uart->write) {
        cfg_fail(dev, IBB_ENOTSUP);
        return IBB_ENOTSUP;
    }
    int n = dev->uart->write(dev->uart->ctx, dev->tx + dev->tx_off, (size_t)(dev->tx_len - dev->tx_off));
    if (n < 0) {
        cfg_fail(dev, n);
        return n;
    }
    dev->tx_off = (uint8_t)(dev->tx_off + n);
    return IBB_OK;
}

/* Send the frame of the current step (state and index) and arm its ACK wait. */
static void cfg_send_step(ublox_t *dev, uint64_t now_us)
{
    int n = IBB_EINVAL;
    switch (dev->cfg_state) {
    case UBLOX_CFG_PRT_OLD:
    case UBLOX_CFG_PRT_NEW:
        n = ubx_build_cfg_prt_uart(dev->tx, sizeof dev->tx, 1u, dev->cfg.baud, UBX_PROTO_UBX | UBX_PROTO_NMEA,
                                   UBX_PROTO_UBX | UBX_PROTO_NMEA);
        dev->wait_id = UBX_ID_CFG_PRT;
        break;
    case UBLOX_CFG_RATE:
        n = ubx_build_cfg_rate(dev->tx, sizeof dev->tx, dev->cfg.meas_rate_ms, 1u, 1u);
        dev->wait_id = UBX_ID_CFG_RATE;
        break;
    case UBLOX_CFG_MSG: {
        const ublox_msg_rate_t *m = &dev->cfg.msgs[dev->cfg_msg_idx];
        n = ubx_build_cfg_msg(dev->tx, sizeof dev->tx, m->cls, m->id, m->rate);
        dev->wait_id = UBX_ID_CFG_MSG;
        break;
    }
    default: return;
    }
    dev->wait_cls = UBX_CLASS_CFG;
    if (n < 0) {
        cfg_fail(dev, n);
        return;
    }
    dev->tx_len = (uint8_t)n;
    dev->tx_off = 0;
    dev->waiting_ack = true;
    dev->deadline_us = now_us + (dev->cfg_state == UBLOX_CFG_PRT_OLD ? BAUD_SETTLE_US : dev->cfg.ack_timeout_us);
    (void)cfg_flush(dev);
}

/* Move to the first step at or after `st` that has something to do. */
static void cfg_enter(ublox_t *dev, ublox_cfg_state_t st, uint64_t now_us)
{
    dev->cfg_attempt = 0;
    if (st == UBLOX_CFG_PRT_OLD && dev->cfg.baud == 0) st = UBLOX_CFG_RATE;
    if (st == UBLOX_CFG_RATE && dev->cfg.meas_rate_ms == 0) st = UBLOX_CFG_MSG;
    if (st == UBLOX_CFG_MSG && dev->cfg_msg_idx >= dev->cfg.n_msgs) st = UBLOX_CFG_DONE;
    dev->cfg_state = st;
    if (st == UBLOX_CFG_DONE) {
        dev->cfg_result = IBB_OK;
        dev->waiting_ack = false;
        return;
    }
    cfg_send_step(dev, now_us);
}

static void cfg_acked(ublox_t *dev, uint64_t now_us)
{
    dev->waiting_ack = false;
    switch (dev->cfg_state) {
    case UBLOX_CFG_PRT_OLD: /* the receiver answered before switching: the new-baud check still runs */
        if (dev->uart && dev->uart->set_baud) {
            int r = set_baud(dev, dev->cfg.baud);
            if (r < 0) {
                cfg_fail(dev, r);
                return;
            }
        }
        cfg_enter(dev, UBLOX_CFG_PRT_NEW, now_us);
        break;
    case UBLOX_CFG_PRT_NEW: cfg_enter(dev, UBLOX_CFG_RATE, now_us); break;
    case UBLOX_CFG_RATE: cfg_enter(dev, UBLOX_CFG_MSG, now_us); break;
    case UBLOX_CFG_MSG:
        dev->cfg_msg_idx++;
        cfg_enter(dev, UBLOX_CFG_MSG, now_us);
        break;
    default: break;
    }
}

int ublox_configure_start(ublox_t *dev, const ublox_config_t *cfg, uint64_t now_us)
{
    if (!dev || !cfg || cfg->n_msgs > UBLOX_MAX_CFG_MSGS || cfg->attempts == 0 || cfg->ack_timeout_us == 0)
        return IBB_EINVAL;
    if (cfg->baud && (cfg->baud < 4800u || cfg->baud > 921600u)) return IBB_EINVAL;
    dev->cfg = *cfg;
    if (cfg->baud && cfg->baud_from && dev->uart && dev->uart->set_baud) {
        int r = set_baud(dev, cfg->baud_from);
        if (r < 0) return r;
    }
    dev->cfg_msg_idx = 0;
    dev->cfg_result = IBB_EBUSY;
    dev->failed_cls = dev->failed_id = 0;
    cfg_enter(dev, UBLOX_CFG_PRT_OLD, now_us);
    return IBB_OK;
}

int ublox_configure_status(const ublox_t *dev)
{
    if (dev->cfg_state == UBLOX_CFG_IDLE) return IBB_ENOENT;
    return dev->cfg_result;
}

/* Write what is left of the current frame, then check the ACK deadline. */
static int cfg_tick(ublox_t *dev, uint64_t now_us)
{
    if (dev->cfg_state == UBLOX_CFG_IDLE || dev->cfg_state == UBLOX_CFG_DONE || dev->cfg_state == UBLOX_CFG_FAILED)
        return IBB_OK;
    int r = cfg_flush(dev);
    if (r < 0) return r;
    if (dev->waiting_ack && now_us >= dev->deadline_us) {
        if (dev->cfg_state == UBLOX_CFG_PRT_OLD) {
            /* No ACK at the old baud is expected (the receiver switches at once): switch too, and
             * let CFG-PRT at the new baud prove the link. */
            cfg_acked(dev, now_us);
            return IBB_OK;
        }
        if (++dev->cfg_attempt >= dev->cfg.attempts) {
            cfg_fail(dev, IBB_ETIMEDOUT);
        } else {
            uint8_t attempt = dev->cfg_attempt;
            cfg_send_step(dev, now_us);
            dev->cfg_attempt = attempt;
        }
    }
    return IBB_OK;
}

static void on_ubx_frame(ublox_t *dev, uint64_t now_us)
{
    const ubx_parser_t *u = &dev->ubx;
    uint8_t acls, aid;
    dev->ubx_frames++;
    int a = ubx_decode_ack(u->cls, u->id, u->payload, u->len, &acls, &aid);
    if (a >= 0) {
        if (dev->waiting_ack && acls == dev->wait_cls && aid == dev->wait_id) {
            if (a == 1) cfg_acked(dev, now_us);
            else cfg_fail(dev, IBB_ENAK);
        }
        return;
    }
    /* Other frames (NAV-PVT, ...) are counted only: the start-up configuration enables none, and
     * the fix comes from the NMEA sentences (ubx_decode_nav_pvt decodes a NAV-PVT for the tools). */
}

/* -------------------------------------------------------------------------- public ---- */

void ublox_init(ublox_t *dev, const hal_uart_t *uart)
{
    memset(dev, 0, sizeof *dev);
    dev->uart = uart;
    nmea_parser_init(&dev->nmea);
    ubx_parser_init(&dev->ubx);
    dev->cfg_state = UBLOX_CFG_IDLE;
    dev->cfg_result = IBB_ENOENT;
}

int ublox_feed(ublox_t *dev, const uint8_t *bytes, size_t n, uint64_t now_us, gnss_fix_t *out)
{
    int got = 0;
    if (!dev || (n && !bytes)) return IBB_EINVAL;
    /* (4): a quiet line closes the open epoch (the rest of it was lost) */
    if (now_us >= dev->last_rx_us && now_us - dev->last_rx_us >= UBLOX_QUIET_CLOSE_US) {
        if (dev->have_pending) got |= close_epoch_why(dev, out, true);
        if (dev->vtg_held) break_chain(dev);
    }
    if (n) dev->last_rx_us = now_us;
    for (size_t i = 0; i < n; i++) {
        if (dev->rx_bytes < UINT16_MAX / 2u) dev->rx_bytes++; /* every byte takes its time on the line */
        const bool was_in_frame = ubx_in_frame(&dev->ubx);
        int u = ubx_feed(&dev->ubx, bytes[i]);
        if (u == UBX_NOT_MINE) {
            nmea_sentence_t s;
            int r = nmea_feed(&dev->nmea, bytes[i], &s);
            if (r < 0) {
                dev->rejected++;
                break_chain(dev);
            } else if (r == 1) {
                dev->sentences++;
                got |= on_sentence(dev, &s, now_us, out);
            }
            continue;
        }
        if (!was_in_frame && ubx_in_frame(&dev->ubx) && dev->nmea.in_sentence) {
            nmea_parser_abort(&dev->nmea);
            dev->rejected++;
            break_chain(dev);
        }
        if (u == UBX_FRAME) on_ubx_frame(dev, now_us);
        else if (u < 0) dev->ubx_errors++;
    }
    (void)cfg_tick(dev, now_us);
    return got;
}

int ublox_poll(ublox_t *dev, uint64_t now_us, gnss_fix_t *out)
{
    uint8_t buf[128];
    int got = 0;
    size_t total = 0;
    if (!dev || !dev->uart || !dev->uart->read) return IBB_EINVAL;
    while (total < POLL_MAX_BYTES) {
        int n = dev->uart->read(dev->uart->ctx, buf, sizeof buf);
        if (n < 0) return n;
        if (n == 0) break;
        total += (size_t)n;
        got |= ublox_feed(dev, buf, (size_t)n, now_us, out);
    }
    if (total == 0) got |= ublox_feed(dev, NULL, 0, now_us, out); /* quiet-line close, ACK timeouts */
    return got;
}
