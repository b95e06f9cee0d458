/*
 * Step-pulse generation for four motors from one fixed-rate timer interrupt (Timer1, CTC at
 * STEP_TICK_HZ) with a 32-bit phase accumulator per motor: each tick adds the motor's phase
 * increment (rate * 2^32 / STEP_TICK_HZ); a carry out makes a step edge. Pulses are one tick
 * high; the increment is <= 2^31, so they are at least one tick low.
 */
#ifndef APF_STEPPER_H
#define APF_STEPPER_H

#include <stdbool.h>
#include <stdint.h>

void stepper_init(void);
void stepper_enable(bool on);
/* New rates [steps/s], |rate| <= MAX_STEP_RATE; called every 1 ms by the ramp. */
void stepper_set_rates(const int32_t rate[4]);
void stepper_positions(int32_t pos[4]);

#endif /* APF_STEPPER_H */
