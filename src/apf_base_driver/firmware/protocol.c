/* Protocol codec, version 2: see protocol.h and ../PROTOCOL.md. Portable C99. */
#include "protocol.h"

#include <string.h>

uint16_t apf_crc16_update(uint16_t crc, uint8_t byte)
{
    crc ^= (uint16_t)((uint16_t)byte << 8);
    for (uint8_t i = 0; i < 8; i++) {
        crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

uint16_t apf_crc16(const uint8_t *data, size_t len)
{
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc = apf_crc16_update(crc, data[i]);
    }
    return crc;
}

int apf_payload_size(uint8_t type)
{
    switch (type) {
    case APF_HELLO:
    case APF_HEARTBEAT:
    case APF_ESTOP:
    case APF_CLEAR_ESTOP:
    case APF_GET_STATUS:
        return 0;
    case APF_SET_RATES:
        return APF_SET_RATES_SIZE;
    case APF_ENABLE:
        return APF_ENABLE_SIZE;
    case APF_HELLO_REPLY:
        return APF_HELLO_REPLY_SIZE;
    case APF_STATUS:
        return APF_STATUS_SIZE;
    case APF_ACK:
        return APF_ACK_SIZE;
    case APF_NAK:
        return APF_NAK_SIZE;
    default:
        return -1;
    }
}

size_t apf_encode(uint8_t *out, uint8_t seq, uint8_t type, const uint8_t *payload, size_t len)
{
    if (len > APF_MAX_PAYLOAD) {
        return 0;
    }
    out[0] = APF_START;
    out[1] = (uint8_t)len;
    out[2] = seq;
    out[3] = type;
    if (len > 0) {
        memcpy(out + APF_HEADER_SIZE, payload, len);
    }
    uint16_t crc = apf_crc16(out + 1, len + 3);
    apf_put_u16(out + APF_HEADER_SIZE + len, crc);
    return len + APF_OVERHEAD;
}

void apf_decoder_init(struct apf_decoder *d)
{
    memset(d, 0, sizeof(*d));
}

void apf_decoder_push(struct apf_decoder *d, uint8_t byte, uint32_t now_ms)
{
    d->last_byte_ms = now_ms;
    if (d->n == 0 && byte != APF_START) {
        d->bytes_skipped++; /* hunting for a start byte: nothing to keep */
        return;
    }
    /* The invariant keeps n < APF_MAX_FRAME here; guard anyway. */
    if (d->n >= sizeof(d->buf)) {
        memmove(d->buf, d->buf + 1, (size_t)(d->n - 1));
        d->n--;
        d->bytes_skipped++;
    }
    d->buf[d->n++] = byte;
}

/* Drop the first k bytes of the buffer, then skip to the next start byte. */
static void drop(struct apf_decoder *d, uint8_t k, bool skipped)
{
    if (skipped) {
        d->bytes_skipped += k;
    }
    uint8_t i = k;
    while (i < d->n && d->buf[i] != APF_START) {
        i++;
        d->bytes_skipped++;
    }
    d->n = (uint8_t)(d->n - i);
    memmove(d->buf, d->buf + i, d->n);
}

bool apf_decoder_expire(struct apf_decoder *d, uint32_t now_ms)
{
    if (d->n == 0 || (uint32_t)(now_ms - d->last_byte_ms) < APF_INTERBYTE_TIMEOUT_MS) {
        return false;
    }
    /* buf[0] is the unfinished frame's start byte (the invariant): the line went quiet inside
     * it, so it was not a frame; rescan the bytes behind it (an ESTOP may be there). */
    d->timeouts++;
    drop(d, 1, true);
    return true;
}

bool apf_decoder_next(struct apf_decoder *d, struct apf_frame *out)
{
    for (;;) {
        if (d->n < APF_HEADER_SIZE) {
            return false; /* buf[0] is START (or empty): wait for the header */
        }
        uint8_t len = d->buf[1];
        uint8_t type = d->buf[3];
        if (len > APF_MAX_PAYLOAD || apf_payload_size(type) != (int)len) {
            drop(d, 1, true); /* not a frame start */
            continue;
        }
        uint8_t end = (uint8_t)(len + APF_OVERHEAD);
        if (d->n < end) {
            return false; /* wait for the rest of the frame */
        }
        uint16_t got = apf_get_u16(d->buf + end - 2);
        if (got != apf_crc16(d->buf + 1, (size_t)len + 3)) {
            d->crc_errors++;
            drop(d, 1, true); /* a real frame may hide inside: rescan after the start byte */
            continue;
        }
        out->seq = d->buf[2];
        out->type = type;
        out->len = len;
        memcpy(out->payload, d->buf + APF_HEADER_SIZE, len);
        d->frames++;
        drop(d, end, false);
        return true;
    }
}

void apf_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

void apf_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

uint16_t apf_get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

uint32_t apf_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

void apf_pack_rates(uint8_t *p, const int32_t rate[APF_WHEEL_COUNT])
{
    for (uint8_t i = 0; i < APF_WHEEL_COUNT; i++) {
        apf_put_u32(p + 4u * i, (uint32_t)rate[i]);
    }
}

void apf_unpack_rates(const uint8_t *p, int32_t rate[APF_WHEEL_COUNT])
{
    for (uint8_t i = 0; i < APF_WHEEL_COUNT; i++) {
        rate[i] = (int32_t)apf_get_u32(p + 4u * i);
    }
}

void apf_pack_hello_reply(uint8_t *p, const struct apf_hello_reply *m)
{
    p[0] = m->protocol_version;
    p[1] = m->wheel_count;
    apf_put_u32(p + 2, m->max_step_rate);
    apf_put_u32(p + 6, m->max_step_accel);
    apf_put_u16(p + 10, m->watchdog_ms);
}

void apf_unpack_hello_reply(const uint8_t *p, struct apf_hello_reply *m)
{
    m->protocol_version = p[0];
    m->wheel_count = p[1];
    m->max_step_rate = apf_get_u32(p + 2);
    m->max_step_accel = apf_get_u32(p + 6);
    m->watchdog_ms = apf_get_u16(p + 10);
}

void apf_pack_status(uint8_t *p, const struct apf_status *m)
{
    apf_pack_rates(p, m->position);
    apf_pack_rates(p + 16, m->rate);
    p[32] = m->flags;
    apf_put_u16(p + 33, m->crc_errors);
    p[35] = m->last_rx_seq;
    apf_put_u32(p + 36, m->uptime_ms);
}

void apf_unpack_status(const uint8_t *p, struct apf_status *m)
{
    apf_unpack_rates(p, m->position);
    apf_unpack_rates(p + 16, m->rate);
    m->flags = p[32];
    m->crc_errors = apf_get_u16(p + 33);
    m->last_rx_seq = p[35];
    m->uptime_ms = apf_get_u32(p + 36);
}
