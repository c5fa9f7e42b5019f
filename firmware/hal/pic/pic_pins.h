/*
 * pic_pins.h - hal_step(), hal_dir() and hal_led() as plain pin writes on the PIC
 * (included by hal.h through -DHAL_TARGET_PINS="pic_pins.h", see pic.mk).
 *
 * The stepper calls them from the timer interrupt with a constant motor
 * number and (for STEP) a constant level, so each expands to one BSF/BCF:
 * no call, no argument passing through SDCC's STK00 pseudo-register, and one
 * hardware stack level less in the interrupt (the 16F877A has 8).
 *
 * STEP: the UCN5804B steps on the rising edge of STEP INPUT (pin 11);
 * Allegro's UCN5804B data sheet gives 3.0 us as the minimum STEP INPUT pulse
 * width. The stepper raises STEP in one tick and lowers it in the next, so
 * the pulse lasts about one tick period (200 us at 5 kHz); a rise and fall
 * on consecutive instructions would last 200 ns at 20 MHz, 15x too short.
 * hal_pic.c turns a tick period under 3 us into a build error.
 *
 * DIR (pin 14): nonzero = forward; the stepper changes it only while STEP is
 * low and at least one tick away from any STEP edge.
 */
#ifndef FUZZYTRACK_PIC_PINS_H
#define FUZZYTRACK_PIC_PINS_H

#include "pic_board.h"

/* Port bit of one motor's STEP / DIR pin (motor 0 = left). */
#define PIC_STEP_MASK(motor) ((uint8_t)((motor) == 0u ? (1u << PIC_STEP_L_BIT) : (1u << PIC_STEP_R_BIT)))
#define PIC_DIR_MASK(motor) ((uint8_t)((motor) == 0u ? (1u << PIC_DIR_L_BIT) : (1u << PIC_DIR_R_BIT)))

/* Written as one conditional expression rather than if/else so that SDCC
 * folds a constant motor and level into a single BSF/BCF without "unreachable
 * code" warnings for the dead branch.
 *
 * PIC16F877A: PORTB has no output latch register, and BSF/BCF on PORTB read
 * the PINS, modify one bit and write all eight back. A STEP line loaded by the
 * driver's input and a long cable can still read low a few cycles after it was
 * driven high, so a BCF on another bit two instructions after "BSF STEP"
 * would write that STEP back low and cut the pulse. So the bits are set in a
 * RAM shadow (pic_portb_shadow, pic_board.h) and the whole byte is copied to
 * PORTB: the port is never read. The PIC18 writes LATB, its output latch,
 * which has no such hazard. */
#if defined(PIC_FAMILY_PIC14)
#define PIC_PORT_B_SET(mask, on) \
    do { \
        pic_portb_shadow = (uint8_t)(((on) != 0u) ? (uint8_t)(pic_portb_shadow | (mask)) \
                                                  : (uint8_t)(pic_portb_shadow & (uint8_t)~(mask))); \
        PORTB = pic_portb_shadow; \
    } while (0)
#else
#define PIC_PORT_B_SET(mask, on) \
    (PIC_OUT_B = (uint8_t)(((on) != 0u) ? (uint8_t)(PIC_OUT_B | (mask)) : (uint8_t)(PIC_OUT_B & (uint8_t)~(mask))))
#endif

#define hal_step(motor, level) \
    do { \
        PIC_PORT_B_SET(PIC_STEP_MASK(motor), (level)); \
    } while (0)

#define hal_dir(motor, level) \
    do { \
        PIC_PORT_B_SET(PIC_DIR_MASK(motor), (level)); \
    } while (0)

/* The drivers' OUTPUT ENABLE on RD2, active low (pic_board.h): the callers
 * pass a constant, so one BSF/BCF. PORTD's other outputs are the LEDs, which
 * have no edge timing, so its read-modify-write is harmless. */
#define hal_enable(on) \
    do { \
        PIC_OE_N = ((on) != 0u) ? 0 : 1; \
    } while (0)

/* LEDs on port D (active high); the callers pass constants, so this is one
 * BSF/BCF as well. */
#define PIC_LED_MASK(led) ((uint8_t)((led) == 0u ? (1u << PIC_LED0_BIT) : (1u << PIC_LED1_BIT)))
#define hal_led(led, on) \
    do { \
        PIC_OUT_D = (uint8_t)(((on) != 0u) ? (uint8_t)(PIC_OUT_D | PIC_LED_MASK(led)) \
                                           : (uint8_t)(PIC_OUT_D & (uint8_t)~PIC_LED_MASK(led))); \
    } while (0)

#endif /* FUZZYTRACK_PIC_PINS_H */
