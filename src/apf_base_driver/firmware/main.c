/*
 * Four-stepper mecanum base firmware, protocol version 2 (../PROTOCOL.md).
 *
 * Interrupts: Timer1 compare (step pulses, STEP_TICK_HZ), Timer0 compare (1 ms clock), USART0
 * RX and UDRE (ring buffers). The main loop decodes frames, runs the controller (replies, ramps,
 * watchdog, 50 Hz STATUS) and sleeps (idle mode) until the next interrupt.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "config.h"
#include "controller.h"
#include "protocol.h"
#include "stepper.h"
#include "uart.h"

static volatile uint32_t s_ms; /* [ms] since power-up */

ISR(TIMER0_COMPA_vect)
{
    s_ms++;
}

static uint32_t millis(void)
{
    uint32_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { t = s_ms; }
    return t;
}

void hal_send(const uint8_t *frame, uint8_t len) { uart_write(frame, len); }
void hal_drivers_enable(bool on) { stepper_enable(on); }
void hal_set_step_rates(const int32_t rate[APF_WHEEL_COUNT]) { stepper_set_rates(rate); }
void hal_get_positions(int32_t pos[APF_WHEEL_COUNT]) { stepper_positions(pos); }

static struct apf_decoder s_dec;
static struct apf_controller s_ctl;
static struct apf_frame s_frame;

/* A watchdog reset leaves the WDT running: stop it before anything else (avr-libc FAQ). */
void wdt_off_at_reset(void) __attribute__((naked, used, section(".init3")));
void wdt_off_at_reset(void)
{
    MCUSR = 0;
    wdt_disable();
}

int main(void)
{
    /* Timer0 CTC, /64: 16 MHz / 64 / 250 = 1 kHz. */
    TCCR0A = (uint8_t)(1u << WGM01);
    TCCR0B = (uint8_t)((1u << CS01) | (1u << CS00));
    OCR0A = (uint8_t)(F_CPU / 64UL / 1000UL - 1UL);
    TIMSK0 = (uint8_t)(1u << OCIE0A);

    stepper_init();
    uart_init();
    apf_decoder_init(&s_dec);
    const struct apf_limits lim = {.max_step_rate = MAX_STEP_RATE,
                                   .max_step_accel = MAX_STEP_ACCEL,
                                   .watchdog_ms = WATCHDOG_MS,
                                   .stop_decel = STOP_DECEL};
    apf_ctl_init(&s_ctl, &lim, &s_dec, 0);
    set_sleep_mode(SLEEP_MODE_IDLE);
#if HW_WATCHDOG
    /* The AVR's own watchdog: a hung main loop resets the chip (pins float, pulses stop). */
    wdt_enable(WDTO_120MS);
#endif
    sei();

    uint8_t last_ms8 = 0;
    for (;;) {
        uint8_t b;
        bool busy = false;
        wdt_reset();
        while (uart_read(&b)) {
            busy = true;
            apf_decoder_push(&s_dec, b, millis());
            while (apf_decoder_next(&s_dec, &s_frame)) {
                apf_ctl_on_frame(&s_ctl, &s_frame, millis());
            }
        }
        /* The RX ring is empty: a frame that stopped arriving APF_INTERBYTE_TIMEOUT_MS ago is
         * dropped, and the frames behind its start byte (an ESTOP) are acted on now. */
        while (apf_decoder_expire(&s_dec, millis())) {
            busy = true;
            while (apf_decoder_next(&s_dec, &s_frame)) {
                apf_ctl_on_frame(&s_ctl, &s_frame, millis());
            }
        }
        uint8_t ms8 = (uint8_t)s_ms; /* one byte: atomic */
        if (busy || ms8 != last_ms8) {
            last_ms8 = ms8;
            apf_ctl_poll(&s_ctl, millis());
        } else {
            /* Nothing new: sleep until the next interrupt (step tick, 1 ms tick or UART). */
            sleep_enable();
            sleep_cpu();
            sleep_disable();
        }
    }
}
