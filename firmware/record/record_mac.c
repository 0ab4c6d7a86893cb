#include "record/record_mac.h"

#include <string.h>

#include "hal/err.h"
#include "record/record.h"
#include "record/store.h"

void record_mac_set_key(record_mac_t *m, const uint8_t key[RECORD_MAC_LEN])
{
    memcpy(m->key, key, RECORD_MAC_LEN);
    m->keyed = true;
}

void record_mac_clear(record_mac_t *m)
{
    secure_zero(m, sizeof(*m));
}

int record_mac_reserve(const record_mac_t *m, uint8_t *buf, size_t n, size_t cap)
{
    if (!m->keyed) {
        return (int)n;
    }
    if (n == 0u || n > cap || cap - n < RECORD_MAC_LEN) {
        return IBB_ENOSPC;
    }
    buf[0] = buf[0] == RECORD_FORMAT_V1 ? RECORD_FORMAT_V1_MAC : RECORD_FORMAT_MAC;
    memset(buf + n, 0xFF, RECORD_MAC_LEN); /* filled by record_mac_chunk() before it is programmed */
    return (int)(n + RECORD_MAC_LEN);
}

/* The tag of the journal's last complete record, or zeros (none, or it has no tag). */
static int previous_tag(const store_t *s, uint8_t prev[RECORD_MAC_LEN])
{
    memset(prev, 0, RECORD_MAC_LEN);
    if (s->n_index == 0u) {
        return IBB_OK;
    }
    const store_entry_t *e = &s->index[s->n_index - 1u];
    if (e->len < 1u + RECORD_MAC_LEN) {
        return IBB_OK;
    }
    const hal_flash_t *f = s->cfg.flash;
    uint8_t fmt = 0;
    int rc = f->read(f->ctx, s->cfg.offset + e->off + STORE_HDR, &fmt, 1);
    if (rc != IBB_OK || !RECORD_FORMAT_HAS_MAC(fmt)) {
        return rc;
    }
    rc = f->read(f->ctx, s->cfg.offset + e->off + STORE_HDR + e->len - RECORD_MAC_LEN, prev, RECORD_MAC_LEN);
    if (rc != IBB_OK) {
        memset(prev, 0, RECORD_MAC_LEN);
    }
    return rc;
}

int record_mac_begin(record_mac_t *m, const store_t *s, const uint8_t *buf, uint32_t len)
{
    m->fed = 0;
    m->content_len = 0;
    if (len < 1u + RECORD_MAC_LEN || !RECORD_FORMAT_HAS_MAC(buf[0])) {
        return IBB_OK; /* queued before the key was set: no tag */
    }
    if (!m->keyed) {
        return IBB_EINVAL; /* cannot happen: reserve() marks records only when keyed */
    }
    const int rc = previous_tag(s, m->prev);
    if (rc != IBB_OK) {
        return rc;
    }
    m->content_len = len - RECORD_MAC_LEN;
    hmac_sha256_init(&m->h, m->key, RECORD_MAC_LEN);
    return IBB_OK;
}

void record_mac_chunk(record_mac_t *m, uint8_t *buf, uint32_t pos, uint32_t n)
{
    if (m->content_len == 0u || m->fed >= m->content_len + 1u) {
        return; /* no tag, or the tag is already in buf */
    }
    const uint32_t end = pos + n;
    if (pos < m->fed) {
        pos = m->fed; /* bytes fed already (cannot happen with sequential chunks) */
    }
    if (end > pos && pos < m->content_len) {
        const uint32_t stop = end < m->content_len ? end : m->content_len;
        if (pos == m->fed) {
            hmac_sha256_update(&m->h, buf + pos, stop - pos);
            m->fed = stop;
        }
    }
    if (end > m->content_len && m->fed == m->content_len) {
        hmac_sha256_update(&m->h, m->prev, RECORD_MAC_LEN);
        hmac_sha256_final(&m->h, buf + m->content_len);
        m->fed = m->content_len + 1u; /* done */
    }
}
