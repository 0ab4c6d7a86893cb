/*
 * libFuzzer target: the receiver byte stream (drivers/ublox.c demux -> drivers/ubx.c + drivers/nmea.c
 * -> fix grouping), fed in chunks whose sizes come from the input, plus nmea_parse() on the input as
 * one string. Any crash, sanitizer report or a fix with out-of-range fields is a finding.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "drivers/nmea.h"
#include "drivers/ublox.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check_fix(const gnss_fix_t *f)
{
    if (f->lat_e7 > 900000000 || f->lat_e7 < -900000000 || f->lon_e7 > 1800000000 || f->lon_e7 < -1800000000) {
        abort(); /* the parser must never hand out an impossible position */
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ublox_t dev;
    ublox_init(&dev, NULL);
    size_t i = 0;
    uint64_t t_us = 0;
    while (i < size) {
        size_t chunk = 1u + (data[i] % 97u);
        if (chunk > size - i) {
            chunk = size - i;
        }
        gnss_fix_t fix;
        if (ublox_feed(&dev, data + i, chunk, t_us, &fix) == 1 && fix.fix_quality != 0) {
            check_fix(&fix);
        }
        i += chunk;
        t_us += 5000;
    }
    char line[NMEA_MAX_LEN + 40];
    size_t n = size < sizeof(line) - 1 ? size : sizeof(line) - 1;
    memcpy(line, data, n);
    line[n] = '\0';
    nmea_sentence_t s;
    if (nmea_parse(line, &s) == 1 && s.pos_valid) {
        if (s.lat_e7 > 900000000 || s.lat_e7 < -900000000) {
            abort();
        }
    }
    return 0;
}
