/* u-blox receiver: first cut, deepened in the next commits. */
#include "drivers/ublox.h"

#include <string.h>

void ublox_init(ublox_t *dev, const hal_uart_t *uart)
{
    memset(dev, 0, sizeof *dev);
    dev->uart = uart;
    nmea_parser_init(&dev->nmea);
}

int ublox_feed(ublox_t *dev, const uint8_t *bytes, size_t n, uint64_t now_us, gnss_fix_t *out)
{
    int got = 0;
    for (size_t i = 0; i < n; i++) {
        nmea_sentence_t s;
        int r = nmea_feed(&dev->nmea, bytes[i], &s);
        if (r < 0) dev->rejected++;
        if (r == 1) {
            dev->sentences++;
            if (s.type == NMEA_GGA) {
                memset(out, 0, sizeof *out);
                out->t_us = now_us;
                got = 1;
                dev->fixes++;
            }
        }
    }
    return got;
}

int ublox_poll(ublox_t *dev, uint64_t now_us, gnss_fix_t *out)
{
    uint8_t buf[128];
    int got = 0;
    if (!dev->uart || !dev->uart->read) return IBB_EINVAL;
    for (;;) {
        int n = dev->uart->read(dev->uart->ctx, buf, sizeof buf);
        if (n < 0) return n;
        if (n == 0) break;
        if (ublox_feed(dev, buf, (size_t)n, now_us, out) == 1) got = 1;
    }
    return got;
}
