/* Two-slot calibration store in flash. See calib_store.h. */
#include "calib/calib_store.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "calib/calib.h"
#include "hal/err.h"

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)(v >> (8 * i));
    }
}

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void fill_nan(float *v, int n)
{
    for (int i = 0; i < n; i++) v[i] = NAN;
}

void calib_record_init(calib_record_t *r)
{
    memset(r, 0, sizeof(*r));
    calib_identity(&r->accel);
    calib_identity(&r->gyro);
    calib_identity(&r->mag);
    fill_nan(r->accel_sigma, 9);
    fill_nan(r->gyro_bias_sigma, 3);
    r->rms_before = r->rms_after = r->gravity = NAN;
    fill_nan(r->mag_sigma, 9);
    r->mag_rms_before_ut = r->mag_rms_after_ut = r->mag_field_ut = NAN;
    fill_nan(r->gyro_sm_sigma, 6);
    r->gyro_rot_rms_before_rad = r->gyro_rot_rms_after_rad = NAN;
}

/* The payload is calib_record_t's fields in declaration order, little endian, with no padding
 * between them: on a little-endian target the struct's bytes are the payload (checked here at
 * compile time, so a layout change or a big-endian target fails the build instead of writing a
 * different record). One copy instead of a call per field. */
#define REC_AT(f, off) _Static_assert(offsetof(calib_record_t, f) == (off), "calib_record_t layout: " #f)
REC_AT(cal_id, 0);
REC_AT(accel, 4);
REC_AT(gyro, 40);
REC_AT(mag, 76);
REC_AT(accel_sigma, 112);
REC_AT(gyro_bias_sigma, 148);
REC_AT(rms_before, 160);
REC_AT(rms_after, 164);
REC_AT(gravity, 168);
REC_AT(poses, 172);
REC_AT(flags, 174);
REC_AT(mag_sigma, CALIB_STORE_PAYLOAD_V1);
REC_AT(mag_rms_before_ut, 212);
REC_AT(mag_rms_after_ut, 216);
REC_AT(mag_field_ut, 220);
REC_AT(gyro_sm_sigma, 224);
REC_AT(gyro_rot_rms_before_rad, 248);
REC_AT(gyro_rot_rms_after_rad, 252);
REC_AT(mag_poses, 256);
REC_AT(gyro_segments, 258);
#undef REC_AT
_Static_assert(sizeof(calib_record_t) == CALIB_STORE_PAYLOAD, "calib_record_t: no trailing padding");
_Static_assert(sizeof(ibb_triad_cal_t) == 36u && offsetof(ibb_triad_cal_t, m) == 12u &&
                   offsetof(ibb_triad_cal_t, b) == 24u,
               "ibb_triad_cal_t layout");
_Static_assert(sizeof(float) == 4u, "float32");
#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "calib_store.c copies calib_record_t as the little-endian payload: a big-endian target needs a field-by-field encoder"
#endif

void calib_record_encode(const calib_record_t *r, uint8_t *out)
{
    memcpy(out, r, CALIB_STORE_PAYLOAD); /* no reserved bytes in version 2 */
}

void calib_record_decode(const uint8_t *in, uint16_t version, calib_record_t *r)
{
    if (version < 2u) {
        calib_record_init(r); /* what version 1 does not carry: not available */
        memcpy(r, in, CALIB_STORE_PAYLOAD_V1);
        r->flags &= (uint16_t)~CALIB_REC_GYRO_SM; /* not defined in version 1 */
        return;
    }
    memcpy(r, in, CALIB_STORE_PAYLOAD);
}

uint32_t calib_store_default_offset(const hal_flash_t *f)
{
    if (f == NULL || f->page_size == 0u || f->size < 2u * f->page_size) {
        return 0;
    }
    return (f->size / f->page_size - 2u) * f->page_size;
}

static bool flash_usable(const hal_flash_t *f, uint32_t offset)
{
    const uint32_t need = CALIB_STORE_HDR + CALIB_STORE_PAYLOAD + 4u;
    return f != NULL && f->read != NULL && f->program != NULL && f->erase_page != NULL && f->page_size >= need &&
           offset % f->page_size == 0u && offset <= f->size && f->size - offset >= 2u * f->page_size;
}

/* payload length of a version this firmware reads, 0 for any other */
static uint16_t payload_of(uint16_t version)
{
    return version == CALIB_STORE_VERSION ? CALIB_STORE_PAYLOAD : (version == 1u ? CALIB_STORE_PAYLOAD_V1 : 0u);
}

/* 0 and the record (decoded into *r) when the slot holds a valid one; IBB_ENOENT when not; or a
 * read error. The slot is read in two parts (header, then the rest) so that only the larger
 * version's image is on the stack. */
static int read_slot(const hal_flash_t *f, uint32_t off, calib_record_t *r, uint32_t *seq)
{
    uint8_t img[CALIB_STORE_HDR + CALIB_STORE_PAYLOAD + 4u];
    int rc = f->read(f->ctx, off, img, CALIB_STORE_HDR);
    if (rc != IBB_OK) {
        return rc;
    }
    const uint16_t version = get_u16(img + 4);
    const uint16_t len = payload_of(version);
    if (get_u32(img) != CALIB_STORE_MAGIC || len == 0u || get_u16(img + 6) != len) {
        return IBB_ENOENT; /* blank, torn header, or a version this firmware does not read */
    }
    rc = f->read(f->ctx, off + CALIB_STORE_HDR, img + CALIB_STORE_HDR, (size_t)len + 4u);
    if (rc != IBB_OK) {
        return rc;
    }
    const uint32_t crc = ibb_crc32(0, img, (size_t)CALIB_STORE_HDR + len);
    if (crc != get_u32(img + CALIB_STORE_HDR + len)) {
        return IBB_ENOENT;
    }
    calib_record_decode(img + CALIB_STORE_HDR, version, r);
    if (calib_check(&r->accel) != IBB_OK || calib_check(&r->gyro) != IBB_OK || calib_check(&r->mag) != IBB_OK) {
        return IBB_ENOENT; /* a valid CRC over implausible values: never apply it */
    }
    *seq = get_u32(img + 8);
    return IBB_OK;
}

/* Newest of the two slots: 0/1, or -1 when none; a read error is returned through *err. *r is
 * the caller's record (the newest one's values on return when there is one): a single record is
 * decoded at a time, and slot 0 is read again when it is the newest, to keep the stack small. */
static int newest_slot(const hal_flash_t *f, uint32_t offset, calib_record_t *r, uint32_t *seq, int *err)
{
    uint32_t sq[2] = {0, 0};
    bool ok[2];
    *err = IBB_OK;
    for (int i = 0; i < 2; i++) {
        const int rc = read_slot(f, offset + (uint32_t)i * f->page_size, r, &sq[i]);
        ok[i] = rc == IBB_OK;
        if (rc != IBB_OK && rc != IBB_ENOENT) {
            *err = rc;
        }
    }
    int best = -1;
    if (ok[0] && ok[1]) {
        best = ((int32_t)(sq[1] - sq[0]) > 0) ? 1 : 0;
    } else if (ok[0]) {
        best = 0;
    } else if (ok[1]) {
        best = 1;
    }
    if (best == 0) { /* *r may hold slot 1's values (valid or not): read slot 0 again */
        uint32_t again = 0;
        const int rc = read_slot(f, offset, r, &again);
        if (rc != IBB_OK || again != sq[0]) {
            *err = rc != IBB_OK ? rc : IBB_EIO;
            return -1; /* the slot changed under us: report, do not guess */
        }
    }
    if (best >= 0) {
        *seq = sq[best];
    }
    return best;
}

int calib_store_load(const hal_flash_t *f, uint32_t offset, calib_record_t *out, int *slot_out, uint32_t *seq_out)
{
    if (!flash_usable(f, offset) || out == NULL) {
        return IBB_EINVAL;
    }
    uint32_t seq = 0;
    int err;
    const int best = newest_slot(f, offset, out, &seq, &err);
    if (best < 0) {
        return err != IBB_OK ? err : IBB_ENOENT;
    }
    if (slot_out != NULL) {
        *slot_out = best;
    }
    if (seq_out != NULL) {
        *seq_out = seq;
    }
    return IBB_OK;
}

int calib_store_save_begin(calib_store_save_t *s, const hal_flash_t *f, uint32_t offset, const calib_record_t *rec)
{
    memset(s, 0, sizeof(*s));
    if (!flash_usable(f, offset) || rec == NULL || calib_check(&rec->accel) != IBB_OK ||
        calib_check(&rec->gyro) != IBB_OK || calib_check(&rec->mag) != IBB_OK) {
        return IBB_EINVAL;
    }
    uint32_t seq = 0;
    int err;
    calib_record_t scratch;
    const int best = newest_slot(f, offset, &scratch, &seq, &err);
    if (best < 0 && err != IBB_OK) {
        return err; /* cannot tell which slot is live: do not risk erasing it */
    }
    s->slot = best < 0 ? 0 : 1 - best;
    s->flash = f;
    s->offset = offset + (uint32_t)s->slot * f->page_size;
    put_u32(s->image, CALIB_STORE_MAGIC);
    put_u16(s->image + 4, CALIB_STORE_VERSION);
    put_u16(s->image + 6, CALIB_STORE_PAYLOAD);
    put_u32(s->image + 8, best < 0 ? 1u : seq + 1u);
    calib_record_encode(rec, s->image + CALIB_STORE_HDR);
    put_u32(s->image + CALIB_STORE_HDR + CALIB_STORE_PAYLOAD, ibb_crc32(0, s->image, CALIB_STORE_HDR + CALIB_STORE_PAYLOAD));
    s->active = true;
    return IBB_OK;
}

__attribute__((noinline)) int calib_store_save_step(calib_store_save_t *s)
{
    if (!s->active) {
        return IBB_EINVAL;
    }
    const hal_flash_t *f = s->flash;
    int rc;
    if (!s->erased) {
        rc = f->erase_page(f->ctx, s->offset);
        s->erased = rc == IBB_OK;
    } else {
        const uint16_t body = CALIB_STORE_HDR + CALIB_STORE_PAYLOAD;
        uint16_t n;
        if (s->done < body) { /* the body in chunks */
            n = (uint16_t)(body - s->done);
            if (n > CALIB_STORE_CHUNK) {
                n = CALIB_STORE_CHUNK;
            }
        } else { /* the CRC, last */
            n = 4;
        }
        rc = f->program(f->ctx, s->offset + s->done, s->image + s->done, n);
        if (rc == IBB_OK) {
            s->done = (uint16_t)(s->done + n);
        }
    }
    if (rc != IBB_OK) {
        s->active = false;
        return rc;
    }
    if (s->done >= sizeof(s->image)) {
        s->active = false;
        /* read back, compared byte for byte with the image (a chunk at a time: this runs in the
         * epoch, so no record or slot image on the stack): a flash that did not take the bits
         * must not pass for saved */
        uint8_t back[CALIB_STORE_CHUNK];
        for (uint16_t o = 0; o < sizeof(s->image); o = (uint16_t)(o + CALIB_STORE_CHUNK)) {
            size_t n = sizeof(s->image) - o;
            if (n > CALIB_STORE_CHUNK) {
                n = CALIB_STORE_CHUNK;
            }
            if (f->read(f->ctx, s->offset + o, back, n) != IBB_OK || memcmp(back, s->image + o, n) != 0) {
                return IBB_EIO;
            }
        }
        return 0;
    }
    return 1;
}

int calib_store_save(const hal_flash_t *f, uint32_t offset, const calib_record_t *rec)
{
    static calib_store_save_t s; /* 296 B: kept off the small stack */
    int rc = calib_store_save_begin(&s, f, offset, rec);
    if (rc != IBB_OK) {
        return rc;
    }
    while ((rc = calib_store_save_step(&s)) == 1) {
    }
    return rc;
}
