/*
 * Host test driver for the firmware codec (../protocol.c), used by test/test_firmware_codec.py.
 * Reads commands on stdin, one per line, answers one line each:
 *   crc HEX                  -> HEX4 (CRC-16/CCITT-FALSE of the bytes)
 *   encode TYPE SEQ V...     -> frame HEX; V are the message's fields in protocol.py's order
 *   decode HEX               -> fresh decoder fed byte by byte: "frame TYPE SEQ V... |" per
 *                               frame, then "end CRC_ERRORS"
 *   timed END T1 HEX1 T2 HEX2 ... -> fresh decoder; at each time Ti [ms] the expired frames are
 *                               dropped (apf_decoder_expire), then HEXi is fed byte by byte; at END
 *                               the same expiry: frames as for decode, then
 *                               "end CRC_ERRORS TIMEOUTS"
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../protocol.h"

static size_t unhex(const char *s, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (s[0] && s[1] && n < cap) {
        unsigned v;
        if (sscanf(s, "%2x", &v) != 1) break;
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

static void print_hex(const uint8_t *p, size_t n)
{
    for (size_t i = 0; i < n; i++) printf("%02x", p[i]);
}

static void print_fields(uint8_t type, const uint8_t *p)
{
    switch (type) {
    case APF_SET_RATES: {
        int32_t r[4];
        apf_unpack_rates(p, r);
        printf(" %" PRId32 " %" PRId32 " %" PRId32 " %" PRId32, r[0], r[1], r[2], r[3]);
        break;
    }
    case APF_ENABLE:
        printf(" %u", p[0]);
        break;
    case APF_HELLO_REPLY: {
        struct apf_hello_reply h;
        apf_unpack_hello_reply(p, &h);
        printf(" %u %u %" PRIu32 " %" PRIu32 " %u", h.protocol_version, h.wheel_count,
               h.max_step_rate, h.max_step_accel, h.watchdog_ms);
        break;
    }
    case APF_STATUS: {
        struct apf_status s;
        apf_unpack_status(p, &s);
        for (int i = 0; i < 4; i++) printf(" %" PRId32, s.position[i]);
        for (int i = 0; i < 4; i++) printf(" %" PRId32, s.rate[i]);
        printf(" %u %u %u %" PRIu32, s.flags, s.crc_errors, s.last_rx_seq, s.uptime_ms);
        break;
    }
    case APF_ACK:
        printf(" %u %u", p[0], p[1]);
        break;
    case APF_NAK:
        printf(" %u %u %u", p[0], p[1], p[2]);
        break;
    default:
        break;
    }
}

static void encode(char *args)
{
    long long v[16] = {0};
    int n = 0;
    for (char *tok = strtok(args, " \n"); tok && n < 16; tok = strtok(NULL, " \n"))
        v[n++] = strtoll(tok, NULL, 10);
    uint8_t type = (uint8_t)v[0], seq = (uint8_t)v[1];
    const long long *f = v + 2;
    uint8_t payload[APF_MAX_PAYLOAD];
    int size = apf_payload_size(type);
    if (size < 0) {
        printf("error unknown type\n");
        return;
    }
    switch (type) {
    case APF_SET_RATES: {
        int32_t r[4] = {(int32_t)f[0], (int32_t)f[1], (int32_t)f[2], (int32_t)f[3]};
        apf_pack_rates(payload, r);
        break;
    }
    case APF_ENABLE:
        payload[0] = (uint8_t)f[0];
        break;
    case APF_HELLO_REPLY: {
        struct apf_hello_reply h = {(uint8_t)f[0], (uint8_t)f[1], (uint32_t)f[2], (uint32_t)f[3],
                                    (uint16_t)f[4]};
        apf_pack_hello_reply(payload, &h);
        break;
    }
    case APF_STATUS: {
        struct apf_status s;
        for (int i = 0; i < 4; i++) s.position[i] = (int32_t)f[i];
        for (int i = 0; i < 4; i++) s.rate[i] = (int32_t)f[4 + i];
        s.flags = (uint8_t)f[8];
        s.crc_errors = (uint16_t)f[9];
        s.last_rx_seq = (uint8_t)f[10];
        s.uptime_ms = (uint32_t)f[11];
        apf_pack_status(payload, &s);
        break;
    }
    case APF_ACK:
        payload[0] = (uint8_t)f[0];
        payload[1] = (uint8_t)f[1];
        break;
    case APF_NAK:
        payload[0] = (uint8_t)f[0];
        payload[1] = (uint8_t)f[1];
        payload[2] = (uint8_t)f[2];
        break;
    default:
        break;
    }
    uint8_t frame[APF_MAX_FRAME];
    size_t len = apf_encode(frame, seq, type, payload, (size_t)size);
    printf("frame ");
    print_hex(frame, len);
    printf("\n");
}

static void print_frames(struct apf_decoder *d)
{
    struct apf_frame f;
    while (apf_decoder_next(d, &f)) {
        printf("frame %u %u", f.type, f.seq);
        print_fields(f.type, f.payload);
        printf(" |");
    }
}

static void expire(struct apf_decoder *d, uint32_t now_ms)
{
    while (apf_decoder_expire(d, now_ms)) {
        print_frames(d);
    }
}

static void timed(char *args, uint8_t *bytes, size_t cap)
{
    struct apf_decoder d;
    apf_decoder_init(&d);
    char *tok = strtok(args, " \n");
    uint32_t end_ms = tok ? (uint32_t)strtoul(tok, NULL, 10) : 0;
    while ((tok = strtok(NULL, " \n")) != NULL) {
        uint32_t t = (uint32_t)strtoul(tok, NULL, 10);
        char *hex = strtok(NULL, " \n");
        if (hex == NULL) break;
        expire(&d, t);
        size_t n = unhex(hex, bytes, cap);
        for (size_t i = 0; i < n; i++) {
            apf_decoder_push(&d, bytes[i], t);
            print_frames(&d);
        }
    }
    expire(&d, end_ms);
    printf("end %u %u\n", d.crc_errors, d.timeouts);
}

int main(void)
{
    static char line[1 << 20];
    static uint8_t bytes[1 << 19];
    while (fgets(line, sizeof(line), stdin)) {
        if (strncmp(line, "crc ", 4) == 0) {
            size_t n = unhex(line + 4, bytes, sizeof(bytes));
            printf("%04x\n", apf_crc16(bytes, n));
        } else if (strncmp(line, "encode ", 7) == 0) {
            encode(line + 7);
        } else if (strncmp(line, "decode ", 7) == 0) {
            size_t n = unhex(line + 7, bytes, sizeof(bytes));
            struct apf_decoder d;
            struct apf_frame f;
            apf_decoder_init(&d);
            for (size_t i = 0; i < n; i++) {
                apf_decoder_push(&d, bytes[i], 0);
                while (apf_decoder_next(&d, &f)) {
                    printf("frame %u %u", f.type, f.seq);
                    print_fields(f.type, f.payload);
                    printf(" |");
                }
            }
            printf("end %u\n", d.crc_errors);
        } else if (strncmp(line, "timed ", 6) == 0) {
            timed(line + 6, bytes, sizeof(bytes));
        } else {
            printf("error unknown command\n");
        }
        fflush(stdout);
    }
    return 0;
}
