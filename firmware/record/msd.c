#include "record/msd.h"

#include <math.h>
#include <string.h>

#include "hal/err.h"
#include "util/ibb_math.h"

typedef struct bits {
    uint8_t *p;
    size_t cap, nbits;
    bool over;
} bits_t;

static void put(bits_t *b, uint32_t v, unsigned n)
{
    for (unsigned i = n; i > 0u; i--) {
        const size_t byte = b->nbits / 8u;
        if (byte >= b->cap) {
            b->over = true;
            return;
        }
        if (b->nbits % 8u == 0u) {
            b->p[byte] = 0;
        }
        if ((v >> (i - 1u)) & 1u) {
            b->p[byte] = (uint8_t)(b->p[byte] | (0x80u >> (b->nbits % 8u)));
        }
        b->nbits++;
    }
}

/* Index of a VIN character in the permitted alphabet "0-9 A-H J-N P R-Z" (33 characters). */
static int vin_index(char c)
{
    static const char k[] = "0123456789ABCDEFGHJKLMNPRSTUVWXYZ";
    for (int i = 0; k[i] != '\0'; i++) {
        if (k[i] == c) {
            return i;
        }
    }
    return -1;
}

static int32_t to_mas(double deg, bool ok)
{
    if (!ok || !isfinite(deg) || fabs(deg) > 180.0) {
        return 0x7FFFFFFF;
    }
    return ibb_lround_i32(deg * 3600000.0);
}

static int16_t clamp_delta(double d)
{
    if (d > 511.0) {
        return 511;
    }
    if (d < -512.0) {
        return -512;
    }
    return (int16_t)ibb_lround_i32(d);
}

/* Days from 1970-01-01 of a civil date (proleptic Gregorian). */
static int64_t days_from_civil(int64_t y, unsigned m, unsigned d)
{
    y -= m <= 2u;
    const int64_t era = (y >= 0 ? y : y - 399) / 400;
    const unsigned yoe = (unsigned)(y - era * 400);
    const unsigned doy = (153u * (m + (m > 2u ? (unsigned)-3 : 9u)) + 2u) / 5u + d - 1u;
    const unsigned doe = yoe * 365u + yoe / 4u - yoe / 100u + doy;
    return era * 146097 + (int64_t)doe - 719468;
}

int msd_from_record(const ibb_record_t *r, const msd_vehicle_t *v, uint8_t message_id, msd_fields_t *f)
{
    memset(f, 0, sizeof(*f));
    f->message_id = message_id;
    f->automatic = true;
    f->test_call = v->test_call;
    f->vehicle_type = v->vehicle_type;
    memcpy(f->vin, v->vin, sizeof(f->vin));
    f->vin[17] = '\0';
    f->propulsion = v->propulsion;
    f->passengers = v->passengers;
    const bool pos = r->nav_state != 0u; /* NAV_STATE_NONE */
    /* sigma_h_m is the horizontal DRMS: 2 DRMS holds 95-98 % of a 2-D Gaussian error whatever its
     * ellipticity, so "95 % within 150 m" (EN 15722) is 2 sigma_h <= 150 m. */
    f->position_trusted = pos && isfinite(r->sigma_h_m) && 2.0f * r->sigma_h_m <= 150.0f;
    f->lat_mas = to_mas(r->lat_deg, pos);
    f->lon_mas = to_mas(r->lon_deg, pos);
    if (pos && isfinite(r->heading_deg)) {
        float h = fmodf(r->heading_deg, 360.0f);
        if (h < 0.0f) {
            h += 360.0f;
        }
        unsigned d = (unsigned)(h / 2.0f + 0.5f);
        f->direction = (uint8_t)(d >= 180u ? 0u : d);
    } else {
        f->direction = 255u;
    }
    if ((r->flags & RECORD_F_UTC_VALID) != 0u && r->utc_month >= 1u && r->utc_month <= 12u) {
        const int64_t t = days_from_civil(r->utc_year, r->utc_month, r->utc_day) * 86400 +
                          (int64_t)r->utc_hour * 3600 + (int64_t)r->utc_min * 60 + (int64_t)r->utc_sec;
        f->timestamp = t > 0 && t < 4294967295LL ? (uint32_t)t : 0u;
    }
    /* Recent locations: N1 = position 1 s before t0 relative to t0, N2 = 2 s before relative to N1
     * (the pre-crash ring is at 2 Hz, its last sample at t0). */
    const int n = r->pre_n;
    if (pos && f->lat_mas != 0x7FFFFFFF && n >= 3) {
        const int32_t la1 = r->pre_lat_e7[n - 3], lo1 = r->pre_lon_e7[n - 3];
        if (la1 != 0x7FFFFFFF && lo1 != 0x7FFFFFFF) {
            const double m1a = (double)la1 * 0.36, m1o = (double)lo1 * 0.36; /* 1e-7 deg -> mas */
            f->have_n1 = true;
            f->n1_dlat = clamp_delta((m1a - (double)f->lat_mas) / 100.0);
            f->n1_dlon = clamp_delta((m1o - (double)f->lon_mas) / 100.0);
            if (n >= 5 && r->pre_lat_e7[n - 5] != 0x7FFFFFFF && r->pre_lon_e7[n - 5] != 0x7FFFFFFF) {
                f->have_n2 = true;
                f->n2_dlat = clamp_delta(((double)r->pre_lat_e7[n - 5] * 0.36 - m1a) / 100.0);
                f->n2_dlon = clamp_delta(((double)r->pre_lon_e7[n - 5] * 0.36 - m1o) / 100.0);
            }
        }
    }
    return IBB_OK;
}

int msd_encode(const msd_fields_t *f, uint8_t *out, size_t cap)
{
    if (f->vehicle_type < 1u || f->vehicle_type > 13u || strlen(f->vin) != 17u || f->passengers > 255 ||
        f->n1_dlat < -512 || f->n1_dlat > 511 || f->n1_dlon < -512 || f->n1_dlon > 511 || f->n2_dlat < -512 ||
        f->n2_dlat > 511 || f->n2_dlon < -512 || f->n2_dlon > 511) {
        return IBB_EINVAL;
    }
    uint8_t m[MSD_MAX_BYTES];
    bits_t b = {m, sizeof(m), 0, false};
    put(&b, 0, 1);                                  /* MSDMessage extension bit */
    put(&b, 0, 1);                                  /* optionalAdditionalData absent */
    put(&b, 0, 1);                                  /* MSDStructure extension bit */
    put(&b, f->have_n1 ? 1u : 0u, 1);
    put(&b, f->have_n2 ? 1u : 0u, 1);
    put(&b, f->passengers >= 0 ? 1u : 0u, 1);
    put(&b, f->message_id, 8);
    put(&b, f->automatic ? 1u : 0u, 1);
    put(&b, f->test_call ? 1u : 0u, 1);
    put(&b, f->position_trusted ? 1u : 0u, 1);
    put(&b, 0, 1);                                  /* vehicleType extension bit */
    put(&b, (uint32_t)(f->vehicle_type - 1u), 4);   /* root index of 13 values */
    for (int i = 0; i < 17; i++) {
        const int k = vin_index(f->vin[i]);
        if (k < 0) {
            return IBB_EINVAL;
        }
        put(&b, (uint32_t)k, 6);
    }
    put(&b, 0, 1);                                  /* propulsion extension bit */
    for (unsigned i = 0; i < 7u; i++) {             /* presence of the 7 DEFAULT FALSE booleans, */
        put(&b, (f->propulsion >> i) & 1u, 1);      /* gasoline first: only TRUE ones are sent */
    }
    for (unsigned i = 0; i < 7u; i++) {
        if ((f->propulsion >> i) & 1u) {
            put(&b, 1, 1);
        }
    }
    put(&b, f->timestamp, 32);
    put(&b, (uint32_t)f->lat_mas ^ 0x80000000u, 32); /* offset from -2^31 */
    put(&b, (uint32_t)f->lon_mas ^ 0x80000000u, 32);
    put(&b, f->direction, 8);
    if (f->have_n1) {
        put(&b, (uint32_t)(f->n1_dlat + 512), 10);
        put(&b, (uint32_t)(f->n1_dlon + 512), 10);
    }
    if (f->have_n2) {
        put(&b, (uint32_t)(f->n2_dlat + 512), 10);
        put(&b, (uint32_t)(f->n2_dlon + 512), 10);
    }
    if (f->passengers >= 0) {
        put(&b, (uint32_t)f->passengers, 8);
    }
    if (b.over) {
        return IBB_ENOSPC;
    }
    const size_t mlen = (b.nbits + 7u) / 8u;
    if (mlen + 2u > cap || mlen + 2u > MSD_MAX_BYTES || mlen > 127u) {
        return IBB_ENOSPC;
    }
    out[0] = 2;                                     /* ECallMessage.id: MSD format version 2 */
    out[1] = (uint8_t)mlen;                         /* OCTET STRING length determinant (< 128) */
    memcpy(out + 2, m, mlen);
    return (int)(mlen + 2u);
}
