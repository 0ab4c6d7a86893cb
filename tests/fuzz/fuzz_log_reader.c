/*
 * libFuzzer target: the native-log reader (firmware/log) with resynchronisation, fed in chunks whose
 * sizes come from the input, and every good record decoded. Invariant checked: every byte fed is
 * inside a good frame or counted as skipped (exactly so when no frame of an unknown type was met,
 * since those are counted but not handed to the callback).
 */
#include <stdint.h>
#include <stdlib.h>

#include "log/ibb_log.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static uint64_t good_bytes;

static void on_rec(void *user, uint8_t type, const uint8_t *p, size_t len, uint64_t off)
{
    (void)user;
    (void)off;
    good_bytes += len + IBB_LOG_FRAME_OVERHEAD;
    if (type == IBB_REC_HEADER) {
        ibb_log_header_t h;
        (void)ibb_log_decode_header(p, len, &h);
    } else if (type == IBB_REC_IMU) {
        ibb_log_imu_t r;
        (void)ibb_log_decode_imu(p, len, &r);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ibb_log_reader_t r;
    good_bytes = 0;
    ibb_log_reader_init(&r, 0, on_rec, NULL);
    size_t i = 0;
    while (i < size) {
        size_t chunk = 1u + (size_t)data[i] * 17u;
        if (chunk > size - i) {
            chunk = size - i;
        }
        ibb_log_reader_feed(&r, data + i, chunk);
        i += chunk;
    }
    ibb_log_reader_finish(&r);
    const uint64_t seen = good_bytes + r.stats.skipped_bytes;
    if (seen > (uint64_t)size || (r.stats.unknown_records == 0 && seen != (uint64_t)size)) {
        abort();
    }
    return 0;
}
