#include "record/store.h"

#include <string.h>

#include "hal/err.h"
#include "log/ibb_log.h"

#define MAX_TRIES 3u

static uint32_t pad4(uint32_t n)
{
    return (n + 3u) & ~3u;
}

static uint32_t rd32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void wr32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static bool is_dirty(const store_t *s, uint32_t page)
{
    return (s->dirty[page / 8u] & (1u << (page % 8u))) != 0u;
}

__attribute__((noinline)) static void set_dirty(store_t *s, uint32_t page, bool d)
{
    if (d) {
        s->dirty[page / 8u] = (uint8_t)(s->dirty[page / 8u] | (1u << (page % 8u)));
    } else {
        s->dirty[page / 8u] = (uint8_t)(s->dirty[page / 8u] & ~(1u << (page % 8u)));
    }
}

static int fl_read(const store_t *s, uint32_t off, uint8_t *buf, size_t len)
{
    return s->cfg.flash->read(s->cfg.flash->ctx, s->cfg.offset + off, buf, len);
}

/* True when [off, off+len) reads as erased. */
static int blank(const store_t *s, uint32_t off, uint32_t len, bool *is_blank)
{
    uint8_t b[64];
    *is_blank = true;
    while (len > 0u) {
        const uint32_t n = len < sizeof(b) ? len : (uint32_t)sizeof(b);
        const int rc = fl_read(s, off, b, n);
        if (rc != IBB_OK) {
            return rc;
        }
        for (uint32_t i = 0; i < n; i++) {
            if (b[i] != 0xFFu) {
                *is_blank = false;
                return IBB_OK;
            }
        }
        off += n;
        len -= n;
    }
    return IBB_OK;
}

static int payload_crc(const store_t *s, uint32_t off, uint32_t len, uint32_t *crc)
{
    uint8_t b[64];
    uint32_t c = 0;
    while (len > 0u) {
        const uint32_t n = len < sizeof(b) ? len : (uint32_t)sizeof(b);
        const int rc = fl_read(s, off, b, n);
        if (rc != IBB_OK) {
            return rc;
        }
        c = ibb_crc32(c, b, n);
        off += n;
        len -= n;
    }
    *crc = c;
    return IBB_OK;
}

/* A committed entry into the index (or counted when the index is full). */
__attribute__((noinline)) static void index_add(store_t *s, uint32_t off, uint32_t seq, uint32_t len)
{
    if (s->n_index < STORE_INDEX_MAX) {
        s->index[s->n_index].off = off;
        s->index[s->n_index].seq = seq;
        s->index[s->n_index].len = len;
        s->n_index++;
    } else {
        s->index_overflow++;
    }
}

/* Examine the entry at pos. *kind: 0 end of journal, 1 complete, 2 torn, 3 corrupt header. */
static int probe(const store_t *s, uint32_t pos, int *kind, uint32_t *seq, uint32_t *len, uint32_t *ext)
{
    uint8_t h[STORE_HDR];
    int rc = fl_read(s, pos, h, sizeof(h));
    if (rc != IBB_OK) {
        return rc;
    }
    bool all_ff = true;
    for (size_t i = 0; i < sizeof(h); i++) {
        all_ff = all_ff && h[i] == 0xFFu;
    }
    if (all_ff) {
        *kind = 0;
        return IBB_OK;
    }
    *seq = rd32(h + 4);
    *len = rd32(h + 8);
    const uint32_t room = s->cfg.size - pos;
    if (rd32(h) != STORE_MAGIC || rd32(h + 12) != ibb_crc32(0, h, 12) || *len == 0u || *len > RECORD_MAX_BYTES ||
        STORE_HDR + pad4(*len) + STORE_TRL > room) {
        *kind = 3;
        return IBB_OK;
    }
    *ext = STORE_HDR + pad4(*len) + STORE_TRL;
    uint8_t t[STORE_TRL];
    rc = fl_read(s, pos + STORE_HDR + pad4(*len), t, sizeof(t));
    if (rc != IBB_OK) {
        return rc;
    }
    uint32_t crc = 0;
    rc = payload_crc(s, pos + STORE_HDR, *len, &crc);
    if (rc != IBB_OK) {
        return rc;
    }
    *kind = (rd32(t + 4) == STORE_COMMIT && rd32(t) == crc) ? 1 : 2;
    return IBB_OK;
}

int store_mount(store_t *s, const store_config_t *cfg)
{
    memset(s, 0, sizeof(*s));
    if (cfg->flash == NULL || cfg->flash->read == NULL || cfg->flash->program == NULL ||
        cfg->flash->erase_page == NULL || cfg->flash->page_size == 0u) {
        return IBB_EINVAL;
    }
    const uint32_t page = cfg->flash->page_size;
    if (cfg->size == 0u || cfg->offset % page != 0u || cfg->size % page != 0u || cfg->offset > cfg->flash->size ||
        cfg->size > cfg->flash->size - cfg->offset || cfg->size / page > STORE_MAX_PAGES || cfg->chunk_bytes < 2u ||
        (cfg->chunk_bytes & 1u) != 0u) {
        return IBB_EINVAL;
    }
    s->cfg = *cfg;
    s->page = page;
    uint32_t pos = 0, max_seq = 0;
    bool any = false;
    while (pos + STORE_HDR <= cfg->size) {
        int kind = 0;
        uint32_t seq = 0, len = 0, ext = 0;
        int rc = probe(s, pos, &kind, &seq, &len, &ext);
        if (rc != IBB_OK) {
            return rc;
        }
        if (kind == 0) {
            break;
        }
        if (kind == 3) {
            /* A torn header of ours, or flash that was never erased. The writer resumes after a
             * torn header at the next page start, so the journal goes on at the first later page
             * that starts with a valid header; if none does, it ends at the next page. */
            s->corrupt++;
            const uint32_t next = pos - pos % page + page;
            uint32_t p = next;
            bool found = false;
            while (!found && p + STORE_HDR <= cfg->size) {
                int k2 = 0;
                uint32_t s2 = 0, l2 = 0, e2 = 0;
                rc = probe(s, p, &k2, &s2, &l2, &e2);
                if (rc != IBB_OK) {
                    return rc;
                }
                found = k2 == 1 || k2 == 2;
                if (!found) {
                    p += page;
                }
            }
            pos = found ? p : next;
            if (!found) {
                break;
            }
            continue;
        }
        if (!any || seq > max_seq) {
            max_seq = seq;
        }
        any = true;
        if (kind == 1) {
            index_add(s, pos, seq, len);
        } else {
            s->torn++;
        }
        pos += ext;
    }
    if (pos > cfg->size) {
        pos = cfg->size;
    }
    /* The rest of the head's page must be blank, else resume at the next page. */
    if (pos < cfg->size && pos % page != 0u) {
        bool b = true;
        int rc = blank(s, pos, page - pos % page, &b);
        if (rc != IBB_OK) {
            return rc;
        }
        if (!b) {
            pos = pos - pos % page + page;
        }
    }
    s->head = pos;
    for (uint32_t p = (pos + page - 1u) / page; p < cfg->size / page; p++) {
        bool b = true;
        int rc = blank(s, p * page, page, &b);
        if (rc != IBB_OK) {
            return rc;
        }
        set_dirty(s, p, !b);
    }
    s->next_seq = any ? max_seq + 1u : 1u;
    s->mounted = true;
    return IBB_OK;
}

bool store_can_append(const store_t *s)
{
    return s->mounted && s->q_n < STORE_QUEUE;
}

int store_append(store_t *s, ibb_record_t *rec)
{
    if (!s->mounted) {
        return IBB_EINVAL;
    }
    if (s->q_n >= STORE_QUEUE) {
        s->dropped_queue++;
        return IBB_ENOSPC;
    }
    const uint8_t slot = (uint8_t)((s->q_head + s->q_n) % STORE_QUEUE);
    rec->seq = s->next_seq;
    rec->flags |= RECORD_F_LOCKED;
    int n = record_encode(rec, s->q[slot], sizeof(s->q[slot]));
    if (n >= 0) {
        n = record_mac_reserve(&s->mac, s->q[slot], (size_t)n, sizeof(s->q[slot])); /* the chain tag */
    }
    if (n < 0) {
        return n;
    }
    s->next_seq++;
    s->q_len[slot] = (uint16_t)n;
    s->q_seq[slot] = rec->seq;
    s->q_n++;
    return IBB_OK;
}

/* If a page in [off, off+len) still needs an erase, erase the first such page (one operation):
 * returns 1 then; 0 when the span is ready; negative on error. */
static int ensure_erased(store_t *s, uint32_t off, uint32_t len, bool in_write)
{
    for (uint32_t p = off / s->page; p <= (off + len - 1u) / s->page; p++) {
        if (is_dirty(s, p)) {
            const int rc = s->cfg.flash->erase_page(s->cfg.flash->ctx, s->cfg.offset + p * s->page);
            if (rc != IBB_OK) {
                return rc;
            }
            s->erases++;
            if (in_write) {
                s->erases_in_write++;
            }
            set_dirty(s, p, false);
            return 1;
        }
    }
    return 0;
}

static int program(store_t *s, uint32_t off, const uint8_t *buf, uint32_t len)
{
    const int rc = s->cfg.flash->program(s->cfg.flash->ctx, s->cfg.offset + off, buf, len);
    if (rc == IBB_OK) {
        s->programs++;
    }
    return rc;
}

static void pop(store_t *s)
{
    s->q_head = (uint8_t)((s->q_head + 1u) % STORE_QUEUE);
    s->q_n--;
    s->q_tries = 0;
}

/* A failed operation: the entry is abandoned where it is (mount would see it torn or corrupt) and
 * the record is retried as a new entry, at most MAX_TRIES times. */
static int fail(store_t *s, int rc)
{
    s->errors++;
    s->last_err = rc;
    if (s->state == STORE_HEADER) {
        s->head = s->w_off - s->w_off % s->page + s->page; /* header state unknown: next page */
        if (s->head > s->cfg.size) {
            s->head = s->cfg.size;
        }
    } else if (s->state == STORE_PAYLOAD || s->state == STORE_TRAILER) {
        s->head = s->w_off + s->w_ext;
    }
    if (s->state != STORE_ERASE_ALL) {
        s->state = STORE_IDLE;
        if (++s->q_tries >= MAX_TRIES && s->q_n > 0u) {
            pop(s);
        }
    }
    return rc;
}

static int step_erase_all(store_t *s)
{
    const uint32_t pages = s->cfg.size / s->page;
    if (s->erase_next >= pages) {
        s->n_index = 0;
        s->index_overflow = 0;
        s->head = 0;
        s->full = false;
        s->torn = 0;
        s->corrupt = 0;
        memset(s->dirty, 0, sizeof(s->dirty));
        s->state = STORE_IDLE;
        return 0;
    }
    const int rc = s->cfg.flash->erase_page(s->cfg.flash->ctx, s->cfg.offset + s->erase_next * s->page);
    if (rc != IBB_OK) {
        s->errors++;
        s->last_err = rc;
        return rc; /* retried on the next step */
    }
    s->erases++;
    s->erase_next++;
    return 1;
}

int store_step(store_t *s, bool allow_erase)
{
    if (!s->mounted) {
        return 0;
    }
    if (s->state == STORE_ERASE_ALL) {
        return step_erase_all(s);
    }
    if (s->state == STORE_IDLE) {
        if (s->q_n == 0u) {
            if (!allow_erase || s->head >= s->cfg.size) {
                return 0;
            }
            uint32_t span = s->cfg.reserve_bytes;
            if (span > s->cfg.size - s->head) {
                span = s->cfg.size - s->head;
            }
            if (span == 0u) {
                return 0;
            }
            const int rc = ensure_erased(s, s->head, span, false);
            if (rc < 0) {
                s->errors++;
                s->last_err = rc;
            }
            return rc;
        }
        const uint32_t len = s->q_len[s->q_head];
        const uint32_t ext = STORE_HDR + pad4(len) + STORE_TRL;
        if (s->head > s->cfg.size || ext > s->cfg.size - s->head) {
            s->full = true;
            s->dropped_full++;
            s->last_err = IBB_ENOSPC;
            pop(s);
            return IBB_ENOSPC;
        }
        s->w_off = s->head;
        s->w_ext = ext;
        s->w_pos = 0;
        s->state = STORE_HEADER;
    }
    const uint8_t *pl = s->q[s->q_head];
    const uint32_t len = s->q_len[s->q_head];
    const uint32_t plen = pad4(len);
    /* The span of this step: the header, one payload chunk, or the trailer. */
    uint32_t off = s->w_off, n = STORE_HDR;
    if (s->state == STORE_PAYLOAD) {
        n = plen - s->w_pos;
        if (n > s->cfg.chunk_bytes) {
            n = s->cfg.chunk_bytes;
        }
        off = s->w_off + STORE_HDR + s->w_pos;
    } else if (s->state == STORE_TRAILER) {
        off = s->w_off + STORE_HDR + plen;
        n = STORE_TRL;
    }
    int rc = ensure_erased(s, off, n, true);
    if (rc != 0) {
        return rc < 0 ? fail(s, rc) : 1;
    }
    uint8_t b[64];
    if (s->state == STORE_HEADER) {
        wr32(b, STORE_MAGIC);
        wr32(b + 4, s->q_seq[s->q_head]);
        wr32(b + 8, len);
        wr32(b + 12, ibb_crc32(0, b, 12));
    } else if (s->state == STORE_PAYLOAD) {
        if (n > sizeof(b)) {
            n = sizeof(b);
        }
        record_mac_chunk(&s->mac, s->q[s->q_head], s->w_pos, n); /* HMAC of these bytes; the tag when reached */
        for (uint32_t i = 0; i < n; i++) {
            const uint32_t k = s->w_pos + i;
            b[i] = k < len ? pl[k] : 0xFFu;
        }
    } else {
        wr32(b, s->w_crc);
        wr32(b + 4, STORE_COMMIT);
    }
    rc = program(s, off, b, n);
    if (rc != IBB_OK) {
        return fail(s, rc);
    }
    if (s->state == STORE_HEADER) {
        rc = record_mac_begin(&s->mac, s, pl, len); /* previous tag of the chain */
        if (rc != IBB_OK) {
            return fail(s, rc);
        }
        s->state = STORE_PAYLOAD;
        s->w_crc = 0;
    } else if (s->state == STORE_PAYLOAD) {
        /* The CRC of the bytes just programmed (not of the 0xFF padding): spread over the payload's
         * program steps instead of one pass over the whole record in the epoch it is queued. */
        if (s->w_pos < len) {
            s->w_crc = ibb_crc32(s->w_crc, pl + s->w_pos, (size_t)((len - s->w_pos) < n ? (len - s->w_pos) : n));
        }
        s->w_pos += n;
        if (s->w_pos >= plen) {
            s->state = STORE_TRAILER;
        }
    } else {
        index_add(s, s->w_off, s->q_seq[s->q_head], len);
        s->head = s->w_off + s->w_ext;
        s->state = STORE_IDLE;
        pop(s);
    }
    return 1;
}

void store_get_status(const store_t *s, store_status_t *st)
{
    memset(st, 0, sizeof(*st));
    st->records = s->n_index;
    st->capacity_left = s->head < s->cfg.size ? s->cfg.size - s->head : 0u;
    st->full = s->full;
    st->busy = s->state != STORE_IDLE || s->q_n > 0u;
    st->dropped_full = s->dropped_full;
    st->dropped_queue = s->dropped_queue;
    st->torn = s->torn;
    st->corrupt = s->corrupt;
    st->programs = s->programs;
    st->erases = s->erases;
    st->erases_in_write = s->erases_in_write;
    st->errors = s->errors;
    st->last_err = s->last_err;
    st->next_seq = s->next_seq;
}

bool store_has_seq(const store_t *s, uint32_t seq)
{
    for (uint16_t i = 0; i < s->n_index; i++) {
        if (s->index[i].seq == seq) {
            return true;
        }
    }
    return false;
}

bool store_idle(const store_t *s)
{
    return s->state == STORE_IDLE && s->q_n == 0u;
}

uint32_t store_count(const store_t *s)
{
    return s->n_index;
}

int store_read(const store_t *s, uint32_t i, ibb_record_t *rec, uint8_t *buf, size_t cap)
{
    if (!s->mounted || i >= s->n_index) {
        return IBB_ENOENT;
    }
    const store_entry_t *e = &s->index[i];
    if (cap < e->len) {
        return IBB_ENOSPC;
    }
    int rc = fl_read(s, e->off + STORE_HDR, buf, e->len);
    if (rc != IBB_OK) {
        return rc;
    }
    uint8_t t[STORE_TRL];
    rc = fl_read(s, e->off + STORE_HDR + pad4(e->len), t, sizeof(t));
    if (rc != IBB_OK) {
        return rc;
    }
    if (rd32(t) != ibb_crc32(0, buf, e->len) || rd32(t + 4) != STORE_COMMIT) {
        return IBB_EBADMSG;
    }
    rc = record_decode(buf, e->len, rec);
    if (rc != IBB_OK) {
        return rc;
    }
    if (rec->seq != e->seq) {
        return IBB_EBADMSG;
    }
    return IBB_OK;
}

int store_erase_all(store_t *s, uint32_t guard)
{
    if (!s->mounted) {
        return IBB_EINVAL;
    }
    if (guard != STORE_ERASE_GUARD) {
        return IBB_EINVAL;
    }
    if (s->state != STORE_IDLE || s->q_n > 0u) {
        return IBB_EBUSY;
    }
    s->state = STORE_ERASE_ALL;
    s->erase_next = 0;
    return IBB_OK;
}
