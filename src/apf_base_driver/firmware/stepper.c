/* Step/direction pulses from Timer1: see stepper.h. */
#include "stepper.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "board.h"
#include "config.h"

/*
 * 24-bit phase accumulators (avr-gcc's __uint24: a quarter less work in the ISR than 32 bits);
 * increment = rate * 2^24 / STEP_TICK_HZ, computed as (rate * PHASE_SCALE) >> 6 with
 * PHASE_SCALE = round(2^30 / STEP_TICK_HZ): 0.6 ppm error at 40 kHz, resolution
 * 0.0024 steps/s. The increment is capped at 2^23 (= STEP_TICK_HZ / 2), so a motor never steps
 * on two ticks in a row.
 */
typedef __uint24 phase_t;
#define PHASE_SCALE ((uint32_t)((1073741824.0 / (double)STEP_TICK_HZ) + 0.5))
#define PHASE_MAX_INC 0x800000UL

static volatile phase_t s_inc[4]; /* phase increment per tick, written with interrupts off */
static phase_t s_acc[4];          /* phase accumulators, ISR only */
static volatile int16_t s_cnt[4]; /* step counters, wrap; folded into s_pos every 1 ms */
static volatile uint8_t s_neg;    /* bit i: motor i counts down (DIR set for negative) */
static int32_t s_pos[4];          /* step counters [steps], main loop only */
static int16_t s_cnt_seen[4];     /* s_cnt at the last fold */

ISR(TIMER1_COMPA_vect)
{
    /* End the pulses started one tick ago (25 us high at 40 kHz). */
    PIN_LOW(M0_STEP);
    PIN_LOW(M1_STEP);
    PIN_LOW(M2_STEP);
    PIN_LOW(M3_STEP);
    const uint8_t neg = s_neg;
#define APF_MOTOR(i, ...)                    \
    do {                                      \
        phase_t a = s_acc[i];                 \
        phase_t n = a + s_inc[i];             \
        s_acc[i] = n;                         \
        if (n < a) {                          \
            PIN_HIGH(__VA_ARGS__);                 \
            if (neg & (1u << (i))) {          \
                s_cnt[i]--;                   \
            } else {                          \
                s_cnt[i]++;                   \
            }                                 \
        }                                     \
    } while (0)
    APF_MOTOR(0, M0_STEP);
    APF_MOTOR(1, M1_STEP);
    APF_MOTOR(2, M2_STEP);
    APF_MOTOR(3, M3_STEP);
#undef APF_MOTOR
}

static void set_dir(uint8_t i, bool negative)
{
    bool high = negative ^ (bool)((DIR_INVERT_MASK >> i) & 1u);
    switch (i) {
    case 0:
        if (high) { PIN_HIGH(M0_DIR); } else { PIN_LOW(M0_DIR); }
        break;
    case 1:
        if (high) { PIN_HIGH(M1_DIR); } else { PIN_LOW(M1_DIR); }
        break;
    case 2:
        if (high) { PIN_HIGH(M2_DIR); } else { PIN_LOW(M2_DIR); }
        break;
    default:
        if (high) { PIN_HIGH(M3_DIR); } else { PIN_LOW(M3_DIR); }
        break;
    }
}

void stepper_enable(bool on)
{
    bool high = on ^ (bool)EN_ACTIVE_LOW;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (high) {
            PIN_HIGH(EN0_PIN);
#ifdef EN1_PIN
            PIN_HIGH(EN1_PIN);
            PIN_HIGH(EN2_PIN);
            PIN_HIGH(EN3_PIN);
#endif
        } else {
            PIN_LOW(EN0_PIN);
#ifdef EN1_PIN
            PIN_LOW(EN1_PIN);
            PIN_LOW(EN2_PIN);
            PIN_LOW(EN3_PIN);
#endif
        }
    }
}

void stepper_init(void)
{
    stepper_enable(false);
    PIN_OUTPUT(EN0_PIN);
#ifdef EN1_PIN
    PIN_OUTPUT(EN1_PIN);
    PIN_OUTPUT(EN2_PIN);
    PIN_OUTPUT(EN3_PIN);
#endif
    for (uint8_t i = 0; i < 4; i++) {
        set_dir(i, false);
    }
    PIN_OUTPUT(M0_STEP);
    PIN_OUTPUT(M1_STEP);
    PIN_OUTPUT(M2_STEP);
    PIN_OUTPUT(M3_STEP);
    PIN_OUTPUT(M0_DIR);
    PIN_OUTPUT(M1_DIR);
    PIN_OUTPUT(M2_DIR);
    PIN_OUTPUT(M3_DIR);
    /* Timer1 CTC (WGM12), no prescaler: a compare-match interrupt every F_CPU/STEP_TICK_HZ. */
    TCCR1A = 0;
    TCCR1B = (uint8_t)((1u << WGM12) | (1u << CS10));
    OCR1A = (uint16_t)(F_CPU / STEP_TICK_HZ - 1UL);
    TCNT1 = 0;
    TIMSK1 = (uint8_t)(1u << OCIE1A);
}

/* Fold the ISR's 16-bit counters into the 32-bit positions (at most 20 steps/ms apart). */
static void fold_positions(void)
{
    int16_t cnt[4];
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        for (uint8_t i = 0; i < 4; i++) {
            cnt[i] = s_cnt[i];
        }
    }
    for (uint8_t i = 0; i < 4; i++) {
        s_pos[i] += (int16_t)(uint16_t)((uint16_t)cnt[i] - (uint16_t)s_cnt_seen[i]);
        s_cnt_seen[i] = cnt[i];
    }
}

void stepper_set_rates(const int32_t rate[4])
{
    phase_t inc[4];
    fold_positions();
    uint8_t neg = s_neg;
    uint8_t flip = 0;
    for (uint8_t i = 0; i < 4; i++) {
        int32_t r = rate[i];
        uint32_t a = r < 0 ? (uint32_t)0 - (uint32_t)r : (uint32_t)r;
        if (a > MAX_STEP_RATE) {
            a = MAX_STEP_RATE; /* the controller clamps; never let the increment reach 2^31 */
        }
        bool want_neg = (r < 0) || (r == 0 && (neg & (1u << i)));
        if (want_neg != (bool)(neg & (1u << i))) {
            /* Direction change: write DIR now and hold this motor's pulses until the next
             * 1 ms update, so DIR leads the next STEP edge by >= 1 ms (DIR_SETUP_US). */
            flip |= (uint8_t)(1u << i);
            inc[i] = 0;
        } else {
            uint32_t v = (a * PHASE_SCALE + 32UL) >> 6;
            inc[i] = (phase_t)(v > PHASE_MAX_INC ? PHASE_MAX_INC : v);
        }
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        for (uint8_t i = 0; i < 4; i++) {
            s_inc[i] = inc[i];
            if (flip & (1u << i)) {
                set_dir(i, !(neg & (1u << i)));
            }
        }
        s_neg = (uint8_t)(neg ^ flip);
    }
}

void stepper_positions(int32_t pos[4])
{
    fold_positions();
    for (uint8_t i = 0; i < 4; i++) {
        pos[i] = s_pos[i];
    }
}
