/* NMEA parser: first cut (framing only), deepened in the next commits. */
#include "drivers/nmea.h"

#include <string.h>

void nmea_parser_init(nmea_parser_t *p) { memset(p, 0, sizeof *p); }

int nmea_parse(const char *s, nmea_sentence_t *out)
{
    memset(out, 0, sizeof *out);
    if (!s || s[0] != '$') return -NMEA_REJ_BAD_FIELD;
    return 1;
}

int nmea_feed(nmea_parser_t *p, uint8_t byte, nmea_sentence_t *out)
{
    if (byte == '$') { p->in_sentence = true; p->len = 0; }
    if (!p->in_sentence) return 0;
    if (byte == '\r' || byte == '\n') {
        p->in_sentence = false;
        p->buf[p->len] = '\0';
        int r = nmea_parse(p->buf, out);
        if (r > 0) p->accepted++; else p->rejected++;
        return r;
    }
    if (p->len >= NMEA_MAX_LEN) { p->in_sentence = false; p->rejected++; return -NMEA_REJ_TOO_LONG; }
    p->buf[p->len++] = (char)byte;
    return 0;
}

const char *nmea_reject_str(nmea_reject_t r)
{
    switch (r) {
    case NMEA_REJ_NONE: return "none";
    case NMEA_REJ_CHECKSUM: return "bad checksum";
    case NMEA_REJ_MISSING_CHECKSUM: return "missing checksum";
    case NMEA_REJ_TOO_LONG: return "too long";
    case NMEA_REJ_BAD_CHAR: return "bad character";
    case NMEA_REJ_BAD_FIELD: return "bad field";
    case NMEA_REJ_TRUNCATED: return "truncated";
    default: return "?";
    }
}

const char *nmea_type_str(nmea_type_t t)
{
    static const char *const names[] = { "unknown", "GGA", "RMC", "GSA", "GST", "VTG", "GSV", "ZDA", "TXT", "GLL" };
    if ((unsigned)t > NMEA_GLL) return "?";
    return names[t];
}
