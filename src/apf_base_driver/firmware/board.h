/*
 * Pin maps. Each pin is "PORT letter, bit", e.g. D, 2 = PD2. Choose a map with
 * -DPINMAP_CNC_SHIELD_V3 (default) or -DPINMAP_RAMPS_14 (Mega only), or override single pins:
 *   make -C src/apf_base_driver/firmware EXTRA_CFLAGS='-DM3_STEP=C,0 -DM3_DIR=C,1'
 *
 * Motor i is wheel i of SET_RATES / STATUS (the order of the driver's kinematics).
 *
 * Arduino CNC Shield V3 (Protoneer) on an Uno (ATmega328P):
 *   motor  axis  STEP         DIR          EN (all axes)
 *   0      X     D2  = PD2    D5  = PD5    D8 = PB0 (active low)
 *   1      Y     D3  = PD3    D6  = PD6
 *   2      Z     D4  = PD4    D7  = PD7
 *   3      A     D12 = PB4    D13 = PB5    (A-axis jumpers set to clone from D12/D13)
 * The same shield on a Mega 2560 (the Arduino pin numbers map to other AVR ports):
 *   0      X     D2  = PE4    D5  = PE3    D8 = PH5 (active low)
 *   1      Y     D3  = PE5    D6  = PH3
 *   2      Z     D4  = PG5    D7  = PH4
 *   3      A     D12 = PB6    D13 = PB7
 * RAMPS 1.4 on a Mega 2560 (X, Y, Z, E0; one enable pin per driver: all four driven together):
 *   0      X     A0  = PF0    A1  = PF1    D38 = PD7
 *   1      Y     A6  = PF6    A7  = PF7    A2  = PF2
 *   2      Z     D46 = PL3    D48 = PL1    A8  = PK0
 *   3      E0    D26 = PA4    D28 = PA6    D24 = PA2
 */
#ifndef APF_BOARD_H
#define APF_BOARD_H

#include <avr/io.h>

#if !defined(PINMAP_CNC_SHIELD_V3) && !defined(PINMAP_RAMPS_14)
#define PINMAP_CNC_SHIELD_V3 1
#endif

#if defined(__AVR_ATmega328P__)
#define BOARD_NAME "uno"
#if defined(PINMAP_RAMPS_14)
#error "RAMPS 1.4 is a Mega shield"
#endif
#ifndef M0_STEP
#define M0_STEP D, 2
#endif
#ifndef M1_STEP
#define M1_STEP D, 3
#endif
#ifndef M2_STEP
#define M2_STEP D, 4
#endif
#ifndef M3_STEP
#define M3_STEP B, 4
#endif
#ifndef M0_DIR
#define M0_DIR D, 5
#endif
#ifndef M1_DIR
#define M1_DIR D, 6
#endif
#ifndef M2_DIR
#define M2_DIR D, 7
#endif
#ifndef M3_DIR
#define M3_DIR B, 5
#endif
#ifndef EN0_PIN
#define EN0_PIN B, 0
#endif

#elif defined(__AVR_ATmega2560__)
#define BOARD_NAME "mega2560"
#if defined(PINMAP_RAMPS_14)
#define M0_STEP F, 0
#define M1_STEP F, 6
#define M2_STEP L, 3
#define M3_STEP A, 4
#define M0_DIR F, 1
#define M1_DIR F, 7
#define M2_DIR L, 1
#define M3_DIR A, 6
#define EN0_PIN D, 7
#define EN1_PIN F, 2
#define EN2_PIN K, 0
#define EN3_PIN A, 2
#else
#ifndef M0_STEP
#define M0_STEP E, 4
#endif
#ifndef M1_STEP
#define M1_STEP E, 5
#endif
#ifndef M2_STEP
#define M2_STEP G, 5
#endif
#ifndef M3_STEP
#define M3_STEP B, 6
#endif
#ifndef M0_DIR
#define M0_DIR E, 3
#endif
#ifndef M1_DIR
#define M1_DIR H, 3
#endif
#ifndef M2_DIR
#define M2_DIR H, 4
#endif
#ifndef M3_DIR
#define M3_DIR B, 7
#endif
#ifndef EN0_PIN
#define EN0_PIN H, 5
#endif
#endif

#else
#error "unsupported MCU: build for atmega328p (Uno) or atmega2560 (Mega 2560)"
#endif

#ifndef EN_ACTIVE_LOW
#define EN_ACTIVE_LOW 1 /* A4988 / DRV8825 ~EN */
#endif

/* "D, 2" -> PORTD / DDRD / bit 2 */
#define APF_PORT_(p, b) PORT##p
#define APF_DDR_(p, b) DDR##p
#define APF_BIT_(p, b) (b)
#define PIN_PORT(...) APF_PORT_(__VA_ARGS__)
#define PIN_DDR(...) APF_DDR_(__VA_ARGS__)
#define PIN_BIT(...) APF_BIT_(__VA_ARGS__)
#define PIN_OUTPUT(...) (PIN_DDR(__VA_ARGS__) |= (uint8_t)(1u << PIN_BIT(__VA_ARGS__)))
#define PIN_HIGH(...) (PIN_PORT(__VA_ARGS__) |= (uint8_t)(1u << PIN_BIT(__VA_ARGS__)))
#define PIN_LOW(...) (PIN_PORT(__VA_ARGS__) &= (uint8_t) ~(1u << PIN_BIT(__VA_ARGS__)))

#endif /* APF_BOARD_H */
