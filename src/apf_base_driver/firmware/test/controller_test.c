/*
 * Host unit tests of the firmware's protocol behaviour (../controller.c) with a fake HAL and a
 * fake millisecond clock: exact ramps, watchdog instant and its stop_decel ramp, STATUS period,
 * clamping, ESTOP/ENABLE rules. Run by test/test_firmware_codec.py; prints "N passed, M failed".
 */
#include <inttypes.h>
#include <stdio.h>
#include <string.h>

#include "../controller.h"
#include "../protocol.h"

static int passed, failed;
#define CHECK(cond)                                                          \
    do {                                                                     \
        if (cond) {                                                          \
            passed++;                                                        \
        } else {                                                             \
            failed++;                                                        \
            fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #cond); \
        }                                                                    \
    } while (0)

/* --- fake HAL ------------------------------------------------------------------------------ */
static bool hal_enabled;
static int32_t hal_rates[4];
static int hal_rate_calls;
static struct apf_decoder out_dec; /* decodes what the controller sends */
static struct apf_frame out[256];
static int n_out;

void hal_send(const uint8_t *frame, uint8_t len)
{
    for (uint8_t i = 0; i < len; i++) {
        apf_decoder_push(&out_dec, frame[i], 0);
        while (n_out < 256 && apf_decoder_next(&out_dec, &out[n_out])) n_out++;
    }
}
void hal_drivers_enable(bool on) { hal_enabled = on; }
void hal_set_step_rates(const int32_t rate[4])
{
    memcpy(hal_rates, rate, sizeof(hal_rates));
    hal_rate_calls++;
}
void hal_get_positions(int32_t pos[4]) { memset(pos, 0, 4 * sizeof(int32_t)); }

/* --- helpers -------------------------------------------------------------------------------- */
static struct apf_controller ctl;
static struct apf_decoder rx_dec;
static uint32_t now;
static uint8_t host_seq;

static void setup_stop(uint32_t accel, uint32_t stop_decel)
{
    struct apf_limits lim = {.max_step_rate = 20000, .max_step_accel = accel, .watchdog_ms = 300,
                             .stop_decel = stop_decel};
    memset(&out_dec, 0, sizeof(out_dec));
    n_out = 0;
    now = 0;
    host_seq = 0;
    apf_decoder_init(&rx_dec);
    apf_ctl_init(&ctl, &lim, &rx_dec, now);
}

static void setup(uint32_t accel) { setup_stop(accel, 40000); }

/* Send a host frame; return the type of the controller's reply (0 = none) and its NAK error. */
static uint8_t host(uint8_t type, const uint8_t *payload, uint8_t len, uint8_t *error)
{
    struct apf_frame f = {host_seq++, type, len, {0}};
    if (len > 0) memcpy(f.payload, payload, len);
    int before = n_out;
    apf_ctl_on_frame(&ctl, &f, now);
    if (n_out == before) return 0;
    if (error) *error = out[n_out - 1].type == APF_NAK ? out[n_out - 1].payload[2] : 0;
    return out[n_out - 1].type;
}

static uint8_t set_rates(int32_t a, int32_t b, int32_t c, int32_t d, uint8_t *error)
{
    int32_t r[4] = {a, b, c, d};
    uint8_t p[16];
    apf_pack_rates(p, r);
    return host(APF_SET_RATES, p, 16, error);
}

static uint8_t enable(uint8_t on, uint8_t *error) { return host(APF_ENABLE, &on, 1, error); }

static void run_to(uint32_t t)
{
    while (now < t) {
        now++;
        apf_ctl_poll(&ctl, now);
    }
}

/* Advance with a HEARTBEAT every 20 ms (the watchdog stays fed, targets unchanged). */
static void run_fed_to(uint32_t t)
{
    while (now < t) {
        now++;
        if (now % 20 == 0) host(APF_HEARTBEAT, NULL, 0, NULL);
        apf_ctl_poll(&ctl, now);
    }
}

static bool rates_are(int32_t a, int32_t b, int32_t c, int32_t d)
{
    return ctl.rate[0] == a && ctl.rate[1] == b && ctl.rate[2] == c && ctl.rate[3] == d &&
           hal_rates[0] == a && hal_rates[1] == b && hal_rates[2] == c && hal_rates[3] == d;
}

/* --- tests ---------------------------------------------------------------------------------- */
static void test_power_up_and_hello(void)
{
    setup(4000);
    CHECK(!hal_enabled && rates_are(0, 0, 0, 0) && ctl.flags == 0);
    CHECK(host(APF_HELLO, NULL, 0, NULL) == APF_HELLO_REPLY);
    struct apf_hello_reply h;
    apf_unpack_hello_reply(out[n_out - 1].payload, &h);
    CHECK(h.protocol_version == APF_PROTOCOL_VERSION && h.wheel_count == 4 && h.max_step_rate == 20000 &&
          h.max_step_accel == 4000 && h.watchdog_ms == 300);
    CHECK(out[n_out - 1].seq == 0); /* the controller's own SEQ starts at 0 */
}

static void test_ramps_are_exact(void)
{
    uint8_t err;
    setup(4000);
    CHECK(set_rates(1, 0, 0, 0, &err) == APF_NAK && err == APF_NAK_NOT_ENABLED);
    CHECK(set_rates(0, 0, 0, 0, &err) == APF_ACK);
    CHECK(enable(1, &err) == APF_ACK && hal_enabled && (ctl.flags & APF_FLAG_ENABLED));
    CHECK(set_rates(1000, -1000, 4000, 0, &err) == APF_ACK);
    run_fed_to(1);
    CHECK(rates_are(4, -4, 4, 0)); /* 4000 steps/s^2 = 4 steps/s per ms */
    run_fed_to(250);
    CHECK(rates_are(1000, -1000, 1000, 0));
    run_fed_to(1000);
    CHECK(rates_are(1000, -1000, 4000, 0));
    CHECK(set_rates(-1000, -1000, 4000, 0, &err) == APF_ACK); /* reversal: through zero */
    run_fed_to(1250);
    CHECK(ctl.rate[0] == 0);
    run_fed_to(1500);
    CHECK(rates_are(-1000, -1000, 4000, 0));

    setup(4500); /* 4.5 steps/s per ms: the remainder is carried */
    enable(1, NULL);
    set_rates(20000, 0, 0, 0, NULL);
    run_fed_to(1);
    CHECK(ctl.rate[0] == 4);
    run_fed_to(2);
    CHECK(ctl.rate[0] == 9);
    run_fed_to(1000);
    CHECK(ctl.rate[0] == 4500);
}

static void test_watchdog_instant_and_resume(void)
{
    setup(4000);
    enable(1, NULL);
    set_rates(400, 0, 0, -400, NULL);
    run_to(200);
    set_rates(400, 0, 0, -400, NULL); /* last frame at t = 200 ms */
    run_to(499);
    CHECK(!(ctl.flags & APF_FLAG_WATCHDOG_TRIPPED) && ctl.target[0] == 400);
    run_to(500);
    CHECK((ctl.flags & APF_FLAG_WATCHDOG_TRIPPED) && ctl.target[0] == 0 && ctl.target[3] == 0);
    CHECK(ctl.rate[0] == 360 && ctl.rate[3] == -360); /* ramping at stop_decel, not cut */
    run_to(508);
    CHECK(ctl.rate[0] == 40 && ctl.rate[3] == -40);
    run_to(509);
    CHECK(rates_are(0, 0, 0, 0) && hal_enabled);
    CHECK(host(APF_HEARTBEAT, NULL, 0, NULL) == APF_ACK);
    CHECK(ctl.flags & APF_FLAG_WATCHDOG_TRIPPED); /* only SET_RATES clears it */
    CHECK(set_rates(100, 0, 0, 0, NULL) == APF_ACK && !(ctl.flags & APF_FLAG_WATCHDOG_TRIPPED));
}

/* From full speed: a trip stops within 0.1 s + one tick; a zero SET_RATES keeps max_step_accel. */
static void test_fault_stop_is_steeper_than_a_normal_stop(void)
{
    setup(4000);
    enable(1, NULL);
    set_rates(4000, -4000, 4000, -4000, NULL);
    run_fed_to(1000);
    CHECK(rates_are(4000, -4000, 4000, -4000));
    uint32_t last_rx = now; /* run_fed_to's last HEARTBEAT */
    run_to(last_rx + 299);
    CHECK(rates_are(4000, -4000, 4000, -4000) && !(ctl.flags & APF_FLAG_WATCHDOG_TRIPPED));
    run_to(last_rx + 300);
    CHECK((ctl.flags & APF_FLAG_WATCHDOG_TRIPPED) && rates_are(3960, -3960, 3960, -3960));
    run_to(last_rx + 300 + 98);
    CHECK(rates_are(40, -40, 40, -40));
    run_to(last_rx + 300 + 99); /* 4000 / 40 per ms: the 100th ramp tick, counting the trip's */
    CHECK(rates_are(0, 0, 0, 0) && hal_enabled);

    set_rates(4000, -4000, 4000, -4000, NULL); /* clears the trip: back to max_step_accel */
    CHECK(!(ctl.flags & APF_FLAG_WATCHDOG_TRIPPED));
    uint32_t t0 = now;
    run_fed_to(t0 + 1000);
    CHECK(rates_are(4000, -4000, 4000, -4000));
    set_rates(0, 0, 0, 0, NULL); /* a normal stop */
    t0 = now;
    run_fed_to(t0 + 100);
    CHECK(rates_are(3600, -3600, 3600, -3600)); /* 4 steps/s per ms, not 40 */
    run_fed_to(t0 + 999);
    CHECK(rates_are(4, -4, 4, -4));
    run_fed_to(t0 + 1000);
    CHECK(rates_are(0, 0, 0, 0));

    setup_stop(4000, 4500); /* 4.5 steps/s per ms: the remainder is carried */
    enable(1, NULL);
    set_rates(4000, 0, 0, 0, NULL);
    run_fed_to(1000);
    last_rx = now;
    run_to(last_rx + 300);
    CHECK(ctl.rate[0] == 3996);
    run_to(last_rx + 301);
    CHECK(ctl.rate[0] == 3991);
    run_to(last_rx + 300 + 887); /* 888 ramp ticks: 3996 */
    CHECK(ctl.rate[0] == 4);
    run_to(last_rx + 300 + 888); /* 889 > 4000 / 4.5 = 888.9 */
    CHECK(ctl.rate[0] == 0);

    setup_stop(4000, 1000); /* below max_step_accel: max_step_accel is used */
    enable(1, NULL);
    set_rates(400, 0, 0, 0, NULL);
    run_fed_to(1000);
    last_rx = now;
    run_to(last_rx + 300);
    CHECK((ctl.flags & APF_FLAG_WATCHDOG_TRIPPED) && ctl.rate[0] == 396);
}

static void test_status_every_20_ms(void)
{
    setup(4000);
    run_to(100);
    int n = 0;
    uint32_t last = 0;
    bool ok = true;
    for (int i = 0; i < n_out; i++) {
        if (out[i].type != APF_STATUS) continue;
        struct apf_status s;
        apf_unpack_status(out[i].payload, &s);
        ok = ok && s.uptime_ms == last + 20;
        last = s.uptime_ms;
        n++;
    }
    CHECK(n == 5 && ok);
    CHECK(host(APF_GET_STATUS, NULL, 0, NULL) == APF_STATUS);
}

static void test_clamp_scales_all_four(void)
{
    setup(4000);
    enable(1, NULL);
    CHECK(set_rates(30000, 3000, 0, -1500, NULL) == APF_ACK);
    CHECK(ctl.target[0] == 20000 && ctl.target[1] == 2000 && ctl.target[2] == 0 &&
          ctl.target[3] == -1000 && (ctl.flags & APF_FLAG_RATE_CLAMPED));
    CHECK(set_rates(INT32_MIN, 1, 0, INT32_MAX, NULL) == APF_ACK);
    CHECK(ctl.target[0] == -20000 && ctl.target[1] == 0 && ctl.target[3] == 20000);
    CHECK(set_rates(20000, -20000, 0, 0, NULL) == APF_ACK && !(ctl.flags & APF_FLAG_RATE_CLAMPED));
}

static void test_estop_and_enable_rules(void)
{
    uint8_t err;
    setup(4000);
    enable(1, NULL);
    set_rates(2000, 2000, 2000, 2000, NULL);
    run_to(100);
    CHECK(enable(2, &err) == APF_NAK && err == APF_NAK_BAD_PAYLOAD);
    CHECK(host(APF_ESTOP, NULL, 0, NULL) == APF_ACK);
    CHECK(rates_are(0, 0, 0, 0) && !hal_enabled); /* at once */
    CHECK((ctl.flags & APF_FLAG_ESTOP) && !(ctl.flags & APF_FLAG_ENABLED));
    CHECK(set_rates(0, 0, 0, 0, &err) == APF_NAK && err == APF_NAK_ESTOP_ACTIVE);
    CHECK(enable(1, &err) == APF_NAK && err == APF_NAK_ESTOP_ACTIVE);
    CHECK(enable(2, &err) == APF_NAK && err == APF_NAK_ESTOP_ACTIVE);
    CHECK(host(APF_CLEAR_ESTOP, NULL, 0, NULL) == APF_ACK && ctl.flags == 0 && !hal_enabled);
    CHECK(set_rates(5, 0, 0, 0, &err) == APF_NAK && err == APF_NAK_NOT_ENABLED);
    CHECK(enable(1, &err) == APF_ACK && hal_enabled);
    set_rates(2000, 0, 0, 0, NULL);
    run_to(200);
    CHECK(enable(0, &err) == APF_ACK && !hal_enabled && rates_are(0, 0, 0, 0));
    CHECK(ctl.target[0] == 0);
}

/* Send a host frame with an explicit SEQ (host_seq is left alone). */
static uint8_t host_at(uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len,
                       uint8_t *error)
{
    uint8_t saved = host_seq;
    host_seq = seq;
    uint8_t reply = host(type, payload, len, error);
    host_seq = saved;
    return reply;
}

static void test_stale_and_duplicate_commands_are_not_applied(void)
{
    uint8_t err;
    uint8_t p[16];
    int32_t fast[4] = {3000, 3000, 3000, 3000};
    int32_t slow[4] = {100, 100, 100, 100};
    setup(4000);
    enable(1, NULL);                    /* seq 0 */
    apf_pack_rates(p, fast);
    CHECK(host_at(10, APF_SET_RATES, p, 16, &err) == APF_ACK && ctl.target[0] == 3000);
    apf_pack_rates(p, slow);
    CHECK(host_at(11, APF_SET_RATES, p, 16, &err) == APF_ACK && ctl.target[0] == 100);
    apf_pack_rates(p, fast);
    /* The seq-10 frame again (a replay) and seq 11 again (a duplicate): refused, not applied. */
    CHECK(host_at(10, APF_SET_RATES, p, 16, &err) == APF_NAK && err == APF_NAK_STALE_SEQ);
    CHECK(host_at(11, APF_SET_RATES, p, 16, &err) == APF_NAK && err == APF_NAK_STALE_SEQ);
    CHECK(ctl.target[0] == 100 && ctl.stale_rx == 2);
    /* ESTOP is obeyed even with an old SEQ; an old CLEAR_ESTOP cannot undo a newer ESTOP. */
    CHECK(host_at(12, APF_ESTOP, NULL, 0, NULL) == APF_ACK && (ctl.flags & APF_FLAG_ESTOP));
    CHECK(host_at(5, APF_CLEAR_ESTOP, NULL, 0, &err) == APF_NAK && err == APF_NAK_STALE_SEQ);
    CHECK(ctl.flags & APF_FLAG_ESTOP);
    CHECK(host_at(9, APF_ESTOP, NULL, 0, NULL) == APF_ACK);
    CHECK(host_at(13, APF_CLEAR_ESTOP, NULL, 0, NULL) == APF_ACK && !(ctl.flags & APF_FLAG_ESTOP));
    /* Wrap-around: 250 -> 4 is newer. */
    CHECK(host_at(100, APF_ENABLE, (const uint8_t *)"\x01", 1, NULL) == APF_ACK);
    CHECK(host_at(200, APF_SET_RATES, p, 16, NULL) == APF_ACK);
    CHECK(host_at(250, APF_SET_RATES, p, 16, NULL) == APF_ACK);
    apf_pack_rates(p, slow);
    CHECK(host_at(4, APF_SET_RATES, p, 16, NULL) == APF_ACK && ctl.target[0] == 100);
    apf_pack_rates(p, fast);
    CHECK(host_at(200, APF_SET_RATES, p, 16, &err) == APF_NAK && err == APF_NAK_STALE_SEQ);
    /* HELLO starts a new session: a restarted host may begin at any SEQ. */
    CHECK(host_at(200, APF_HELLO, NULL, 0, NULL) == APF_HELLO_REPLY);
    CHECK(host_at(1, APF_SET_RATES, p, 16, NULL) == APF_ACK && ctl.target[0] == 3000);
    apf_pack_rates(p, slow);
    /* So does a watchdog trip (the host is gone). */
    run_to(now + 300);
    CHECK(ctl.flags & APF_FLAG_WATCHDOG_TRIPPED);
    CHECK(host_at(0, APF_SET_RATES, p, 16, NULL) == APF_ACK && ctl.target[0] == 100);
}

/* Decoder: a SET_RATES cut to its header, then ESTOP, then silence. */
static void test_cut_frame_then_estop_is_read_after_the_interbyte_timeout(void)
{
    struct apf_decoder d;
    struct apf_frame f;
    uint8_t rates[APF_MAX_FRAME], estop[APF_MAX_FRAME], payload[16] = {0};
    size_t nr = apf_encode(rates, 7, APF_SET_RATES, payload, 16);
    size_t ne = apf_encode(estop, 8, APF_ESTOP, NULL, 0);
    CHECK(nr == 22 && ne == 6);
    apf_decoder_init(&d);
    for (size_t i = 0; i < 4; i++) apf_decoder_push(&d, rates[i], 1000);
    for (size_t i = 0; i < ne; i++) apf_decoder_push(&d, estop[i], 1000);
    CHECK(!apf_decoder_next(&d, &f)); /* the ESTOP waits inside the unfinished SET_RATES */
    CHECK(!apf_decoder_expire(&d, 1000 + APF_INTERBYTE_TIMEOUT_MS - 1));
    CHECK(apf_decoder_expire(&d, 1000 + APF_INTERBYTE_TIMEOUT_MS));
    CHECK(apf_decoder_next(&d, &f) && f.type == APF_ESTOP && f.seq == 8);
    CHECK(!apf_decoder_expire(&d, 2000) && d.timeouts == 1 && d.n == 0);
    /* A whole frame pushed byte by byte within the timeout is not dropped. */
    for (size_t i = 0; i < nr; i++) {
        CHECK(!apf_decoder_expire(&d, 3000 + (uint32_t)i));
        apf_decoder_push(&d, rates[i], 3000 + (uint32_t)i);
    }
    CHECK(apf_decoder_next(&d, &f) && f.type == APF_SET_RATES && d.timeouts == 1);
}

int main(void)
{
    test_stale_and_duplicate_commands_are_not_applied();
    test_cut_frame_then_estop_is_read_after_the_interbyte_timeout();
    test_power_up_and_hello();
    test_ramps_are_exact();
    test_watchdog_instant_and_resume();
    test_fault_stop_is_steeper_than_a_normal_stop();
    test_status_every_20_ms();
    test_clamp_scales_all_four();
    test_estop_and_enable_rules();
    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
