/*
 * ibb-sim nmea FILE: feed a raw receiver capture (NMEA and UBX bytes mixed; lines that start with '#'
 * are comments) through the firmware's own parsers, byte by byte, with the same demultiplexing as
 * drivers/ublox.c (each byte goes to the UBX parser first, the rest to the NMEA parser). Prints one JSON
 * object per sentence or frame and a last summary line with counts.
 */
#include <errno.h>
#include <stdio.h>
#include <string.h>

#include "commands.h"
#include "drivers/nmea.h"
#include "drivers/ubx.h"
#include "hal/err.h"

typedef struct nmea_counts {
    unsigned long long bytes, comment_lines;
    unsigned sentences, rejected, unknown, ubx_frames, ubx_errors;
    unsigned by_type[16];
    unsigned by_reason[8];
} nmea_counts_t;

static void print_time(const nmea_sentence_t *s)
{
    if (s->time.valid) {
        printf(", \"utc_time\": \"%02u:%02u:%02u.%03u\"", s->time.hour, s->time.min, s->time.sec, s->time.ms);
    }
    if (s->date.valid) {
        printf(", \"utc_date\": \"%04u-%02u-%02u\"", s->date.year, s->date.month, s->date.day);
    }
}

static void print_sentence(const nmea_sentence_t *s, unsigned long long off)
{
    printf("{\"offset\": %llu, \"type\": \"%s\", \"talker\": \"%s\", \"valid\": true", off, nmea_type_str(s->type),
           s->talker);
    print_time(s);
    if (s->pos_valid) {
        printf(", \"lat_deg\": %.7f, \"lon_deg\": %.7f", (double)s->lat_e7 * 1e-7, (double)s->lon_e7 * 1e-7);
    }
    switch (s->type) {
    case NMEA_GGA:
        printf(", \"fix_quality\": %u, \"num_sv\": %u", s->fix_quality, s->num_sv);
        if (s->hdop_valid) printf(", \"hdop\": %.2f", (double)s->hdop);
        if (s->alt_valid) printf(", \"alt_msl_m\": %.3f, \"geoid_sep_m\": %.3f", s->alt_msl_mm * 1e-3, s->geoid_sep_mm * 1e-3);
        break;
    case NMEA_RMC:
    case NMEA_GLL:
        printf(", \"status_active\": %s", s->status_active ? "true" : "false");
        break;
    case NMEA_GSA:
        printf(", \"fix_type\": %u", s->gsa_fix_type);
        if (s->hdop_valid) printf(", \"pdop\": %.2f, \"hdop\": %.2f, \"vdop\": %.2f", (double)s->pdop, (double)s->hdop, (double)s->vdop);
        break;
    case NMEA_GST:
        if (s->gst_valid) {
            printf(", \"rms_m\": %.3f, \"sigma_lat_m\": %.3f, \"sigma_lon_m\": %.3f, \"sigma_alt_m\": %.3f",
                   (double)s->gst_rms_m, (double)s->gst_sigma_lat_m, (double)s->gst_sigma_lon_m, (double)s->gst_sigma_alt_m);
        }
        break;
    case NMEA_TXT: {
        printf(", \"text\": \"");
        for (const char *c = s->text; *c; c++) {
            if (*c == '"' || *c == '\\') putchar('\\');
            putchar(*c);
        }
        printf("\"");
        break;
    }
    default:
        break;
    }
    if (s->speed_valid) printf(", \"speed_mps\": %.3f", (double)s->speed_mps);
    if (s->course_valid) printf(", \"course_deg\": %.2f", (double)s->course_deg);
    printf("}\n");
}

static const char *ubx_name(uint8_t cls, uint8_t id)
{
    if (cls == UBX_CLASS_ACK && id == UBX_ID_ACK_ACK) return "ACK-ACK";
    if (cls == UBX_CLASS_ACK && id == UBX_ID_ACK_NAK) return "ACK-NAK";
    if (cls == UBX_CLASS_NAV && id == UBX_ID_NAV_PVT) return "NAV-PVT";
    if (cls == UBX_CLASS_CFG && id == UBX_ID_CFG_PRT) return "CFG-PRT";
    if (cls == UBX_CLASS_CFG && id == UBX_ID_CFG_MSG) return "CFG-MSG";
    if (cls == UBX_CLASS_CFG && id == UBX_ID_CFG_RATE) return "CFG-RATE";
    return "unknown";
}

static void print_ubx(const ubx_parser_t *u, unsigned long long off)
{
    printf("{\"offset\": %llu, \"type\": \"UBX\", \"name\": \"%s\", \"class\": %u, \"id\": %u, \"length\": %u, "
           "\"valid\": true",
           off, ubx_name(u->cls, u->id), u->cls, u->id, u->len);
    uint8_t acls, aid;
    ubx_nav_pvt_t pvt;
    if (ubx_decode_ack(u->cls, u->id, u->payload, u->len, &acls, &aid) >= 0) { /* 1 ACK, 0 NAK */
        printf(", \"ack_class\": %u, \"ack_id\": %u", acls, aid);
    } else if (u->cls == UBX_CLASS_NAV && u->id == UBX_ID_NAV_PVT &&
               ubx_decode_nav_pvt(u->payload, u->len, &pvt) == IBB_OK) {
        printf(", \"fix_type\": %u, \"num_sv\": %u, \"lat_deg\": %.7f, \"lon_deg\": %.7f, \"height_m\": %.3f, "
               "\"h_acc_m\": %.3f, \"speed_mps\": %.3f",
               pvt.fix_type, pvt.num_sv, pvt.lat_e7 * 1e-7, pvt.lon_e7 * 1e-7, pvt.height_mm * 1e-3,
               pvt.h_acc_mm * 1e-3, pvt.g_speed_mms * 1e-3);
    }
    printf("}\n");
}

int cmd_nmea(int argc, char **argv)
{
    if (argc != 1 || argv[0][0] == '-') {
        fprintf(stderr, "ibb-sim: nmea: usage: ibb-sim nmea FILE\n");
        return 2;
    }
    const char *path = argv[0];
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "ibb-sim: %s: cannot open: %s\n", path, strerror(errno));
        return 2;
    }
    /* a native log is not a receiver capture: its UART bytes would only be found between frames */
    char magic[8];
    const size_t nm = fread(magic, 1, sizeof(magic), f);
    if (nm == sizeof(magic) && memcmp(magic, "IBBLOG\r\n", 8) == 0) {
        fprintf(stderr, "ibb-sim: %s: offset 0: a native .ibb log, not a receiver capture (use ibb-sim replay)\n",
                path);
        fclose(f);
        return 2;
    }
    rewind(f);
    static nmea_parser_t np;
    static ubx_parser_t up;
    nmea_parser_init(&np);
    ubx_parser_init(&up);
    nmea_counts_t c;
    memset(&c, 0, sizeof(c));
    unsigned long long off = 0, start = 0;
    bool line_start = true, in_comment = false;
    int ch;
    while ((ch = fgetc(f)) != EOF) {
        const uint8_t b = (uint8_t)ch;
        c.bytes++;
        off++;
        if (in_comment) {
            if (b == '\n') {
                in_comment = false;
                line_start = true;
            }
            continue;
        }
        if (line_start && b == '#' && !ubx_in_frame(&up) && !np.in_sentence) {
            in_comment = true;
            c.comment_lines++;
            continue;
        }
        line_start = b == '\n';
        const bool was_in_frame = ubx_in_frame(&up);
        const int u = ubx_feed(&up, b);
        if (u == UBX_NOT_MINE) {
            if (b == '$') {
                start = off - 1;
            }
            nmea_sentence_t s;
            const int r = nmea_feed(&np, b, &s);
            if (r == 1) {
                c.sentences++;
                c.by_type[s.type < 16 ? s.type : 0]++;
                if (s.type == NMEA_UNKNOWN) {
                    c.unknown++;
                }
                print_sentence(&s, start);
            } else if (r < 0) {
                c.rejected++;
                c.by_reason[(-r) < 8 ? -r : 0]++;
                printf("{\"offset\": %llu, \"type\": null, \"valid\": false, \"reason\": \"%s\"}\n", start,
                       nmea_reject_str((nmea_reject_t)(-r)));
            }
            continue;
        }
        if (!was_in_frame && ubx_in_frame(&up)) {
            start = off - 2; /* the frame began at its 0xB5 */
            if (np.in_sentence) {
                nmea_parser_abort(&np);
                c.rejected++;
                c.by_reason[NMEA_REJ_TRUNCATED]++;
                printf("{\"offset\": %llu, \"type\": null, \"valid\": false, \"reason\": \"%s\"}\n", start,
                       nmea_reject_str(NMEA_REJ_TRUNCATED));
            }
        }
        if (u == UBX_FRAME) {
            c.ubx_frames++;
            print_ubx(&up, start);
        } else if (u < 0) {
            c.ubx_errors++;
            printf("{\"offset\": %llu, \"type\": \"UBX\", \"valid\": false, \"reason\": \"%s\"}\n", start,
                   up.oversize ? "oversize or bad length" : "bad checksum");
        }
    }
    const int err = ferror(f);
    fclose(f);
    if (err) {
        fprintf(stderr, "ibb-sim: %s: read error\n", path);
        return 2;
    }
    printf("{\"summary\": {\"bytes\": %llu, \"comment_lines\": %llu, \"sentences\": %u, \"unknown\": %u, "
           "\"rejected\": %u, \"ubx_frames\": %u, \"ubx_errors\": %u, \"by_type\": {",
           c.bytes, c.comment_lines, c.sentences, c.unknown, c.rejected, c.ubx_frames, c.ubx_errors);
    bool first = true;
    for (unsigned t = 1; t < 16; t++) {
        if (c.by_type[t]) {
            printf("%s\"%s\": %u", first ? "" : ", ", nmea_type_str((nmea_type_t)t), c.by_type[t]);
            first = false;
        }
    }
    printf("}, \"rejected_by_reason\": {");
    first = true;
    for (unsigned r = 1; r < 8; r++) {
        if (c.by_reason[r]) {
            printf("%s\"%s\": %u", first ? "" : ", ", nmea_reject_str((nmea_reject_t)r), c.by_reason[r]);
            first = false;
        }
    }
    printf("}}}\n");
    if (c.sentences == 0u && c.ubx_frames == 0u) {
        /* the summary is still printed; the status says the input was not what was asked for */
        fprintf(stderr, "ibb-sim: %s: %s\n", path,
                c.bytes == 0u ? "empty file" : "no valid NMEA sentence or UBX frame (not a receiver capture?)");
        return 1;
    }
    return 0;
}
