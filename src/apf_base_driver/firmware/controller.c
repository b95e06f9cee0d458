/* Protocol behaviour of the microcontroller: see controller.h. Portable C99. */
#include "controller.h"

#include <string.h>

static void send(struct apf_controller *c, uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint8_t frame[APF_MAX_FRAME];
    uint8_t n = (uint8_t)apf_encode(frame, c->tx_seq++, type, payload, len);
    hal_send(frame, n);
}

static void ack(struct apf_controller *c, const struct apf_frame *f)
{
    uint8_t p[APF_ACK_SIZE] = {f->seq, f->type};
    send(c, APF_ACK, p, sizeof(p));
}

static void nak(struct apf_controller *c, const struct apf_frame *f, uint8_t error)
{
    uint8_t p[APF_NAK_SIZE] = {f->seq, f->type, error};
    send(c, APF_NAK, p, sizeof(p));
}

/* Zero targets and rates at once (no ramp) and stop the pulses. */
static void stop_now(struct apf_controller *c)
{
    memset(c->target, 0, sizeof(c->target));
    memset(c->rate, 0, sizeof(c->rate));
    hal_set_step_rates(c->rate);
}

static uint32_t abs_u32(int32_t v)
{
    return v < 0 ? (uint32_t)0 - (uint32_t)v : (uint32_t)v;
}

/* Targets above max_step_rate scale all four by one factor (direction of motion kept). */
static void set_targets(struct apf_controller *c, const int32_t want[APF_WHEEL_COUNT])
{
    uint32_t max_abs = 0;
    for (uint8_t i = 0; i < APF_WHEEL_COUNT; i++) {
        uint32_t a = abs_u32(want[i]);
        if (a > max_abs) {
            max_abs = a;
        }
    }
    if (max_abs <= c->lim.max_step_rate) {
        memcpy(c->target, want, sizeof(c->target));
        c->flags &= (uint8_t)~APF_FLAG_RATE_CLAMPED;
        return;
    }
    /* float: 24-bit mantissa is ample for results <= max_step_rate, and cheaper than int64. */
    float scale = (float)c->lim.max_step_rate / (float)max_abs;
    int32_t lim = (int32_t)c->lim.max_step_rate;
    for (uint8_t i = 0; i < APF_WHEEL_COUNT; i++) {
        uint32_t a = abs_u32(want[i]);
        int32_t r = (a == max_abs) ? lim : (int32_t)((float)a * scale); /* truncates to 0 */
        if (r > lim) {
            r = lim;
        }
        c->target[i] = want[i] < 0 ? -r : r;
    }
    c->flags |= APF_FLAG_RATE_CLAMPED;
}

void apf_ctl_init(struct apf_controller *c, const struct apf_limits *lim,
                  const struct apf_decoder *dec, uint32_t now_ms)
{
    memset(c, 0, sizeof(*c));
    c->lim = *lim;
    c->dec = dec;
    c->accel_q = lim->max_step_accel / 1000u;
    c->accel_r = (uint16_t)(lim->max_step_accel % 1000u);
    uint32_t stop = lim->stop_decel > lim->max_step_accel ? lim->stop_decel : lim->max_step_accel;
    c->stop_q = stop / 1000u;
    c->stop_r = (uint16_t)(stop % 1000u);
    c->last_rx_ms = now_ms;
    c->last_ramp_ms = now_ms;
    c->last_status_ms = now_ms;
    hal_drivers_enable(false); /* power-up: disabled, rates zero, not in ESTOP */
    stop_now(c);
}

void apf_ctl_send_status(struct apf_controller *c, uint32_t now_ms)
{
    struct apf_status s;
    hal_get_positions(s.position);
    memcpy(s.rate, c->rate, sizeof(s.rate));
    s.flags = c->flags;
    s.crc_errors = c->dec ? c->dec->crc_errors : 0;
    s.last_rx_seq = c->last_rx_seq;
    s.uptime_ms = now_ms;
    uint8_t p[APF_STATUS_SIZE];
    apf_pack_status(p, &s);
    send(c, APF_STATUS, p, sizeof(p));
}

/*
 * Whether seq is newer (1..127 ahead, modulo 256) than the last state-changing frame's; if so
 * it becomes the last one. A repeat (duplicate) or a SEQ up to 128 behind (replay) is stale.
 */
static bool fresh_seq(struct apf_controller *c, uint8_t seq)
{
    uint8_t d = (uint8_t)(seq - c->cmd_seq);
    if (c->cmd_seq_valid && (d == 0 || d >= 128u)) {
        return false;
    }
    c->cmd_seq = seq;
    c->cmd_seq_valid = true;
    return true;
}

void apf_ctl_on_frame(struct apf_controller *c, const struct apf_frame *f, uint32_t now_ms)
{
    c->last_rx_ms = now_ms; /* any valid frame feeds the watchdog */
    c->last_rx_seq = f->seq;
    if ((f->type == APF_SET_RATES || f->type == APF_ENABLE || f->type == APF_CLEAR_ESTOP) &&
        !fresh_seq(c, f->seq)) {
        c->stale_rx++;
        nak(c, f, APF_NAK_STALE_SEQ); /* a duplicated or replayed command is not applied twice */
        return;
    }
    switch (f->type) {
    case APF_HELLO: {
        c->cmd_seq_valid = false; /* a new host session: its own sequence */
        struct apf_hello_reply h = {APF_PROTOCOL_VERSION, APF_WHEEL_COUNT, c->lim.max_step_rate,
                                    c->lim.max_step_accel, c->lim.watchdog_ms};
        uint8_t p[APF_HELLO_REPLY_SIZE];
        apf_pack_hello_reply(p, &h);
        send(c, APF_HELLO_REPLY, p, sizeof(p));
        break;
    }
    case APF_SET_RATES: {
        int32_t want[APF_WHEEL_COUNT];
        apf_unpack_rates(f->payload, want);
        if (c->flags & APF_FLAG_ESTOP) {
            nak(c, f, APF_NAK_ESTOP_ACTIVE);
            break;
        }
        if (!(c->flags & APF_FLAG_ENABLED) && (want[0] | want[1] | want[2] | want[3]) != 0) {
            nak(c, f, APF_NAK_NOT_ENABLED);
            break;
        }
        set_targets(c, want);
        c->flags &= (uint8_t)~APF_FLAG_WATCHDOG_TRIPPED;
        ack(c, f);
        break;
    }
    case APF_HEARTBEAT:
        ack(c, f);
        break;
    case APF_ESTOP:
        (void)fresh_seq(c, f->seq); /* always obeyed, even stale; a newer one moves the window */
        stop_now(c);
        hal_drivers_enable(false);
        c->flags = (uint8_t)((c->flags | APF_FLAG_ESTOP) & ~APF_FLAG_ENABLED);
        ack(c, f);
        break;
    case APF_CLEAR_ESTOP:
        c->flags &= (uint8_t)~APF_FLAG_ESTOP; /* drivers stay disabled until ENABLE 1 */
        ack(c, f);
        break;
    case APF_ENABLE:
        if (c->flags & APF_FLAG_ESTOP) {
            nak(c, f, APF_NAK_ESTOP_ACTIVE); /* ESTOP first, as apf_base_driver/mcu_sim.py */
        } else if (f->payload[0] > 1) {
            nak(c, f, APF_NAK_BAD_PAYLOAD);
        } else if (f->payload[0] == 1) {
            hal_drivers_enable(true);
            c->flags |= APF_FLAG_ENABLED;
            ack(c, f);
        } else {
            /* Released motors cannot follow a ramp: stop the pulses at once. */
            stop_now(c);
            hal_drivers_enable(false);
            c->flags &= (uint8_t)~APF_FLAG_ENABLED;
            ack(c, f);
        }
        break;
    case APF_GET_STATUS:
        apf_ctl_send_status(c, now_ms);
        break;
    default:
        break; /* microcontroller->host types: nothing to do (they still fed the watchdog) */
    }
}

/* Move each rate towards its target by at most step [steps/s]. */
static void ramp(struct apf_controller *c, uint32_t step)
{
    for (uint8_t i = 0; i < APF_WHEEL_COUNT; i++) {
        int32_t d = c->target[i] - c->rate[i];
        if (d > (int32_t)step) {
            d = (int32_t)step;
        } else if (d < -(int32_t)step) {
            d = -(int32_t)step;
        }
        c->rate[i] += d;
    }
}

void apf_ctl_poll(struct apf_controller *c, uint32_t now_ms)
{
    if ((uint32_t)(now_ms - c->last_rx_ms) >= c->lim.watchdog_ms &&
        !(c->flags & APF_FLAG_WATCHDOG_TRIPPED)) {
        memset(c->target, 0, sizeof(c->target)); /* ramp to rest at stop_decel */
        c->flags |= APF_FLAG_WATCHDOG_TRIPPED;
        c->cmd_seq_valid = false; /* the host is gone: its successor starts a new sequence */
    }
    /* A fault stop (watchdog) ramps at stop_decel, every other ramp at max_step_accel. */
    bool fault = (c->flags & APF_FLAG_WATCHDOG_TRIPPED) != 0;
    uint32_t q = fault ? c->stop_q : c->accel_q;
    uint16_t r = fault ? c->stop_r : c->accel_r;
    uint16_t *acc = fault ? &c->stop_acc : &c->accel_acc;
    uint32_t elapsed = now_ms - c->last_ramp_ms;
    if (elapsed > 0) {
        if (elapsed > 1000u) {
            elapsed = 1000u; /* after a stall: at most one second of ramp */
        }
        uint32_t step = 0;
        for (uint32_t k = 0; k < elapsed; k++) {
            step += q;
            *acc = (uint16_t)(*acc + r);
            if (*acc >= 1000u) {
                *acc = (uint16_t)(*acc - 1000u);
                step++;
            }
        }
        c->last_ramp_ms = now_ms;
        ramp(c, step);
        hal_set_step_rates(c->rate);
    }
    if ((uint32_t)(now_ms - c->last_status_ms) >= APF_STATUS_PERIOD_MS) {
        c->last_status_ms += APF_STATUS_PERIOD_MS;
        if ((uint32_t)(now_ms - c->last_status_ms) >= APF_STATUS_PERIOD_MS) {
            c->last_status_ms = now_ms; /* fell behind: do not burst */
        }
        apf_ctl_send_status(c, now_ms);
    }
}
