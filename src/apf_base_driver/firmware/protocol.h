/*
 * Host <-> microcontroller serial protocol, version 2 (../PROTOCOL.md): CRC, frame encoder,
 * streaming decoder with resynchronisation and an inter-byte timeout, and payload (un)packing.
 *
 * Portable C99, no AVR specifics: the firmware and the host unit tests
 * (test/test_firmware_codec.py) compile this same file and run the same test vectors as the
 * Python codec (apf_base_driver/protocol.py).
 */
#ifndef APF_PROTOCOL_H
#define APF_PROTOCOL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define APF_START 0xA5u
#define APF_MAX_PAYLOAD 64u
#define APF_HEADER_SIZE 4u /* START, LEN, SEQ, TYPE */
#define APF_CRC_SIZE 2u
#define APF_OVERHEAD (APF_HEADER_SIZE + APF_CRC_SIZE)
#define APF_MAX_FRAME (APF_MAX_PAYLOAD + APF_OVERHEAD)
#define APF_PROTOCOL_VERSION 2u
/* An unfinished frame is dropped after this long without a byte [ms] (PROTOCOL.md). */
#define APF_INTERBYTE_TIMEOUT_MS 10u
#define APF_WHEEL_COUNT 4u

/* Message types (TYPE byte). */
enum apf_msg_type {
    APF_HELLO = 0x01,
    APF_SET_RATES = 0x02,
    APF_HEARTBEAT = 0x03,
    APF_ESTOP = 0x04,
    APF_CLEAR_ESTOP = 0x05,
    APF_ENABLE = 0x06,
    APF_GET_STATUS = 0x07,
    APF_HELLO_REPLY = 0x81,
    APF_STATUS = 0x82,
    APF_ACK = 0x90,
    APF_NAK = 0x91,
};

/* Payload sizes [bytes]. */
#define APF_SET_RATES_SIZE 16u
#define APF_ENABLE_SIZE 1u
#define APF_HELLO_REPLY_SIZE 12u
#define APF_STATUS_SIZE 40u
#define APF_ACK_SIZE 2u
#define APF_NAK_SIZE 3u

/* STATUS.flags bits. */
#define APF_FLAG_ENABLED 0x01u
#define APF_FLAG_ESTOP 0x02u
#define APF_FLAG_WATCHDOG_TRIPPED 0x04u
#define APF_FLAG_RATE_CLAMPED 0x08u

/* NAK.error codes. */
enum apf_nak_error {
    APF_NAK_ESTOP_ACTIVE = 1,
    APF_NAK_NOT_ENABLED = 2,
    APF_NAK_BAD_PAYLOAD = 3,
    APF_NAK_STALE_SEQ = 4, /* SET_RATES/ENABLE/CLEAR_ESTOP repeating or older than the last */
};

/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0). */
uint16_t apf_crc16_update(uint16_t crc, uint8_t byte);
uint16_t apf_crc16(const uint8_t *data, size_t len);

/* Payload size of a TYPE, or -1 when the TYPE is unknown. */
int apf_payload_size(uint8_t type);

/*
 * Encode a frame into out (at least len + APF_OVERHEAD bytes). Returns the frame size, or 0 when
 * len > APF_MAX_PAYLOAD.
 */
size_t apf_encode(uint8_t *out, uint8_t seq, uint8_t type, const uint8_t *payload, size_t len);

/* A decoded, CRC-checked frame. */
struct apf_frame {
    uint8_t seq;
    uint8_t type;
    uint8_t len;
    uint8_t payload[APF_MAX_PAYLOAD];
};

/*
 * Streaming decoder. Invariant between calls: buf is empty, or starts with APF_START and holds
 * an incomplete prefix of a plausible frame.
 */
struct apf_decoder {
    uint8_t buf[APF_MAX_FRAME];
    uint8_t n;             /* bytes in buf */
    uint16_t crc_errors;   /* frames whose CRC failed (wraps) */
    uint32_t bytes_skipped; /* bytes discarded while hunting for a frame start */
    uint32_t frames;       /* valid frames decoded */
    uint32_t last_byte_ms; /* when the last byte was pushed [ms] */
    uint16_t timeouts;     /* unfinished frames dropped by the inter-byte timeout (wraps) */
};

void apf_decoder_init(struct apf_decoder *d);
/* Add one byte received at now_ms. Then call apf_decoder_next() until it returns false. */
void apf_decoder_push(struct apf_decoder *d, uint8_t byte, uint32_t now_ms);
/*
 * Call when no byte is waiting: if the buffered unfinished frame's last byte came
 * APF_INTERBYTE_TIMEOUT_MS or more before now_ms, drop its start byte (counted in timeouts) and
 * return true; then call apf_decoder_next() until it returns false (frames that were behind the
 * dropped start), and apf_decoder_expire() again until it returns false.
 */
bool apf_decoder_expire(struct apf_decoder *d, uint32_t now_ms);
/* Take the next complete valid frame out of the buffered bytes; false when none is complete. */
bool apf_decoder_next(struct apf_decoder *d, struct apf_frame *out);

/* Little-endian field access. */
void apf_put_u16(uint8_t *p, uint16_t v);
void apf_put_u32(uint8_t *p, uint32_t v);
uint16_t apf_get_u16(const uint8_t *p);
uint32_t apf_get_u32(const uint8_t *p);

/* Typed payloads. */
struct apf_hello_reply {
    uint8_t protocol_version;
    uint8_t wheel_count;
    uint32_t max_step_rate;  /* [steps/s] */
    uint32_t max_step_accel; /* [steps/s^2] */
    uint16_t watchdog_ms;    /* [ms] */
};

struct apf_status {
    int32_t position[APF_WHEEL_COUNT]; /* [steps], wraps */
    int32_t rate[APF_WHEEL_COUNT];     /* current step rates [steps/s] */
    uint8_t flags;
    uint16_t crc_errors;
    uint8_t last_rx_seq;
    uint32_t uptime_ms; /* [ms], wraps */
};

void apf_pack_rates(uint8_t *p, const int32_t rate[APF_WHEEL_COUNT]);
void apf_unpack_rates(const uint8_t *p, int32_t rate[APF_WHEEL_COUNT]);
void apf_pack_hello_reply(uint8_t *p, const struct apf_hello_reply *m);
void apf_unpack_hello_reply(const uint8_t *p, struct apf_hello_reply *m);
void apf_pack_status(uint8_t *p, const struct apf_status *m);
void apf_unpack_status(const uint8_t *p, struct apf_status *m);

#endif /* APF_PROTOCOL_H */
