/*
 * The protocol's behaviour (PROTOCOL.md "Behaviour of the microcontroller"): replies, flags,
 * ESTOP latch, watchdog (fault stop at stop_decel), rate clamping, acceleration-limited ramps
 * and the 50 Hz STATUS stream.
 *
 * Portable C99: it touches hardware only through the four hal_* functions below, which the
 * firmware implements on the AVR (main.c) and a host test can implement in plain C.
 */
#ifndef APF_CONTROLLER_H
#define APF_CONTROLLER_H

#include <stdbool.h>
#include <stdint.h>

#include "protocol.h"

#define APF_STATUS_PERIOD_MS 20u /* 50 Hz STATUS stream */

/* Hardware hooks, implemented by the firmware (or a test). */
void hal_send(const uint8_t *frame, uint8_t len);           /* queue a frame for the UART */
void hal_drivers_enable(bool on);                           /* stepper drivers' enable pin */
void hal_set_step_rates(const int32_t rate[APF_WHEEL_COUNT]); /* [steps/s], signed */
void hal_get_positions(int32_t pos[APF_WHEEL_COUNT]);       /* step counters [steps] */

struct apf_limits {
    uint32_t max_step_rate;  /* [steps/s] per motor */
    uint32_t max_step_accel; /* [steps/s^2] */
    uint16_t watchdog_ms;    /* [ms] */
    uint32_t stop_decel;     /* [steps/s^2] after a watchdog trip (at least max_step_accel) */
};

struct apf_controller {
    struct apf_limits lim;
    const struct apf_decoder *dec; /* for STATUS.crc_errors */
    int32_t target[APF_WHEEL_COUNT]; /* [steps/s] */
    int32_t rate[APF_WHEEL_COUNT];   /* current (ramped) rates [steps/s] */
    uint8_t flags;                   /* APF_FLAG_* */
    uint8_t tx_seq;
    uint8_t last_rx_seq;
    /* SEQ of the newest state-changing frame (SET_RATES, ENABLE, CLEAR_ESTOP, ESTOP); a
     * SET_RATES/ENABLE/CLEAR_ESTOP repeating it or older is NAKed STALE_SEQ, not applied.
     * Forgotten (cmd_seq_valid false) at power-up, on HELLO and on a watchdog trip. */
    uint8_t cmd_seq;
    bool cmd_seq_valid;
    uint16_t stale_rx; /* frames refused as stale (wraps) */
    uint32_t last_rx_ms;     /* time of the last valid frame [ms] */
    uint32_t last_ramp_ms;   /* [ms] */
    uint32_t last_status_ms; /* [ms] */
    uint32_t accel_q;        /* max_step_accel / 1000: rate change per ms [steps/s] */
    uint16_t accel_r;        /* max_step_accel % 1000, carried in accel_acc */
    uint16_t accel_acc;
    uint32_t stop_q;         /* the same for stop_decel, used while WATCHDOG_TRIPPED is set */
    uint16_t stop_r;
    uint16_t stop_acc;
};

void apf_ctl_init(struct apf_controller *c, const struct apf_limits *lim,
                  const struct apf_decoder *dec, uint32_t now_ms);
/* Act on one valid frame received at now_ms. */
void apf_ctl_on_frame(struct apf_controller *c, const struct apf_frame *f, uint32_t now_ms);
/* Call often (every main-loop pass): ramps, watchdog, STATUS stream. */
void apf_ctl_poll(struct apf_controller *c, uint32_t now_ms);
/* Send a STATUS frame now. */
void apf_ctl_send_status(struct apf_controller *c, uint32_t now_ms);

#endif /* APF_CONTROLLER_H */
