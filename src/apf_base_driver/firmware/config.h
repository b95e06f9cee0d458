/*
 * Compile-time tunables. Override any of them on the make command line, e.g.
 *   make -C src/apf_base_driver/firmware EXTRA_CFLAGS='-DMAX_STEP_ACCEL=40000'
 */
#ifndef APF_CONFIG_H
#define APF_CONFIG_H

#ifndef F_CPU
#define F_CPU 16000000UL /* [Hz] */
#endif

#ifndef UART_BAUD
#define UART_BAUD 500000UL /* [bit/s], PROTOCOL.md: 8N1; exact at 16 and 8 MHz */
#endif

/* Step-pulse timer (Timer1, CTC): one tick is one chance per motor to make a step edge. */
#ifndef STEP_TICK_HZ
#define STEP_TICK_HZ 40000UL /* [Hz]: 400 CPU cycles per tick at 16 MHz */
#endif

/*
 * A step pulse is high for one tick and low for at least one tick, so a motor steps at most at
 * STEP_TICK_HZ / 2. The high time (1/STEP_TICK_HZ = 25 us) is far above the A4988's 1 us and
 * the DRV8825's 1.9 us.
 */
#ifndef MAX_STEP_RATE
#define MAX_STEP_RATE (STEP_TICK_HZ / 2UL) /* [steps/s] per motor */
#endif

#ifndef MAX_STEP_ACCEL
#define MAX_STEP_ACCEL 4000UL /* [steps/s^2]: the robot's config/driver.yaml max_step_accel */
#endif

#ifndef WATCHDOG_MS
#define WATCHDOG_MS 300U /* [ms] without a valid frame -> ramp to zero at STOP_DECEL */
#endif

/*
 * Fault-stop deceleration [steps/s^2]: after a watchdog trip the rates ramp to zero at this
 * rate instead of MAX_STEP_ACCEL (4000 steps/s -> 0 in 0.1 s), so a dead host leaves the robot
 * stopped quickly. The larger of the two is used. Not reported in HELLO_REPLY.
 */
#ifndef STOP_DECEL
#define STOP_DECEL 40000UL
#endif

/*
 * DIR-to-STEP setup time. After a direction change the firmware writes the DIR pin and holds
 * that motor's pulses for the next 1 ms ramp period, so the real setup time is >= 1 ms, far
 * above this minimum (A4988: 200 ns, DRV8825: 650 ns). Checked in simavr.
 */
#ifndef DIR_SETUP_US
#define DIR_SETUP_US 2U /* [us] */
#endif

/* 1: the AVR hardware watchdog resets the chip when the main loop stops for 120 ms. */
#ifndef HW_WATCHDOG
#define HW_WATCHDOG 1
#endif

/* Bit i set: motor i's DIR pin is inverted (a mirrored motor), so + still means forward. */
#ifndef DIR_INVERT_MASK
#define DIR_INVERT_MASK 0x00U
#endif

#if MAX_STEP_RATE > STEP_TICK_HZ / 2UL
#error "MAX_STEP_RATE must be at most STEP_TICK_HZ / 2 (one tick high, one tick low)"
#endif
#if (F_CPU % STEP_TICK_HZ) != 0
#error "STEP_TICK_HZ must divide F_CPU (exact tick period)"
#endif
#if (F_CPU / STEP_TICK_HZ) > 65536UL
#error "STEP_TICK_HZ too low for Timer1 without a prescaler"
#endif

#endif /* APF_CONFIG_H */
