/* Two-slot calibration store in flash. See calib_store.h. */
#include "calib/calib_store.h"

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

static void put_f32(uint8_t **p, float v)
{
    uint32_t u;
    memcpy(&u, &v, sizeof(u));
    put_u32(*p, u);
    *p += 4;
}

static float get_f32(const uint8_t **p)
{
    const uint32_t u = get_u32(*p);
    float v;
    memcpy(&v, &u, sizeof(v));
    *p += 4;
    return v;
}

static void put_triad(uint8_t **p, const ibb_triad_cal_t *t)
{
    for (int i = 0; i < 3; i++) put_f32(p, t->sf[i]);
    for (int i = 0; i < 3; i++) put_f32(p, t->m[i]);
    for (int i = 0; i < 3; i++) put_f32(p, t->b[i]);
}

static void get_triad(const uint8_t **p, ibb_triad_cal_t *t)
{
    for (int i = 0; i < 3; i++) t->sf[i] = get_f32(p);
    for (int i = 0; i < 3; i++) t->m[i] = get_f32(p);
    for (int i = 0; i < 3; i++) t->b[i] = get_f32(p);
}

void calib_record_encode(const calib_record_t *r, uint8_t *out)
{
    uint8_t *p = out;
    put_u32(p, r->cal_id);
    p += 4;
    put_triad(&p, &r->accel);
    put_triad(&p, &r->gyro);
    put_triad(&p, &r->mag);
    for (int i = 0; i < 9; i++) put_f32(&p, r->accel_sigma[i]);
    for (int i = 0; i < 3; i++) put_f32(&p, r->gyro_bias_sigma[i]);
    put_f32(&p, r->rms_before);
    put_f32(&p, r->rms_after);
    put_f32(&p, r->gravity);
    put_u16(p, r->poses);
    put_u16(p + 2, r->flags);
    p += 4;
    memset(p, 0xFF, (size_t)(out + CALIB_STORE_PAYLOAD - p)); /* reserved, erased value */
}

void calib_record_decode(const uint8_t *in, calib_record_t *r)
{
    const uint8_t *p = in;
    r->cal_id = get_u32(p);
    p += 4;
    get_triad(&p, &r->accel);
    get_triad(&p, &r->gyro);
    get_triad(&p, &r->mag);
    for (int i = 0; i < 9; i++) r->accel_sigma[i] = get_f32(&p);
    for (int i = 0; i < 3; i++) r->gyro_bias_sigma[i] = get_f32(&p);
    r->rms_before = get_f32(&p);
    r->rms_after = get_f32(&p);
    r->gravity = get_f32(&p);
    r->poses = get_u16(p);
    r->flags = get_u16(p + 2);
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

/* 0 and the record when slot holds a valid one; IBB_ENOENT when not; or a read error */
static int read_slot(const hal_flash_t *f, uint32_t off, calib_record_t *r, uint32_t *seq)
{
    uint8_t img[CALIB_STORE_HDR + CALIB_STORE_PAYLOAD + 4u];
    const int rc = f->read(f->ctx, off, img, sizeof(img));
    if (rc != IBB_OK) {
        return rc;
    }
    if (get_u32(img) != CALIB_STORE_MAGIC || get_u16(img + 4) != CALIB_STORE_VERSION ||
        get_u16(img + 6) != CALIB_STORE_PAYLOAD) {
        return IBB_ENOENT; /* blank, torn header, or a version this firmware does not read */
    }
    const uint32_t crc = ibb_crc32(0, img, CALIB_STORE_HDR + CALIB_STORE_PAYLOAD);
    if (crc != get_u32(img + CALIB_STORE_HDR + CALIB_STORE_PAYLOAD)) {
        return IBB_ENOENT;
    }
    calib_record_decode(img + CALIB_STORE_HDR, r);
    if (calib_check(&r->accel) != IBB_OK || calib_check(&r->gyro) != IBB_OK || calib_check(&r->mag) != IBB_OK) {
        return IBB_ENOENT; /* a valid CRC over implausible values: never apply it */
    }
    *seq = get_u32(img + 8);
    return IBB_OK;
}

/* newest of the two slots: 0/1, or -1 when none; a read error is returned through *err */
static int newest_slot(const hal_flash_t *f, uint32_t offset, calib_record_t *r, uint32_t *seq, int *err)
{
    calib_record_t rec[2];
    uint32_t sq[2] = {0, 0};
    bool ok[2];
    *err = IBB_OK;
    for (int i = 0; i < 2; i++) {
        const int rc = read_slot(f, offset + (uint32_t)i * f->page_size, &rec[i], &sq[i]);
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
    if (best >= 0) {
        if (r != NULL) {
            *r = rec[best];
        }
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
    const int best = newest_slot(f, offset, NULL, &seq, &err);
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

int calib_store_save_step(calib_store_save_t *s)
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
        /* read back: a flash that did not take the bits must not pass for saved */
        calib_record_t r;
        uint32_t seq;
        const int v = read_slot(f, s->offset, &r, &seq);
        return v == IBB_OK ? 0 : IBB_EIO;
    }
    return 1;
}

int calib_store_save(const hal_flash_t *f, uint32_t offset, const calib_record_t *rec)
{
    static calib_store_save_t s; /* 200 B: kept off the small stack */
    int rc = calib_store_save_begin(&s, f, offset, rec);
    if (rc != IBB_OK) {
        return rc;
    }
    while ((rc = calib_store_save_step(&s)) == 1) {
    }
    return rc;
}
