/*
 * hal.h - the thin hardware layer under the portable firmware logic.
 *
 * firmware/src/ calls only these functions; firmware/hal/pic/ implements them
 * on the PIC16F877A / PIC18F4550 and firmware/hal/host/ on the host (logging
 * every call, for the unit tests and the Python virtual robot).
 *
 * Calling contexts:
 *  - hal_step() and hal_dir() are called from app_tick(), i.e. from the timer
 *    interrupt, and only from there. They must be short and must not call
 *    other functions (on the PIC16F877A the hardware return stack has 8
 *    levels: interrupt -> app_tick -> hal_step is 3 of them; see
 *    firmware/README.md, "Stack budget").
 *  - hal_uart_tx() and hal_led() are called from the main loop only
 *    (app_rx_byte / app_poll), never from the interrupt.
 */
#ifndef FUZZYTRACK_HAL_H
#define FUZZYTRACK_HAL_H

#include <stdint.h>

/* Motor numbers and levels. */
#define HAL_MOTOR_LEFT 0u
#define HAL_MOTOR_RIGHT 1u
#define HAL_DIR_FORWARD 1u
#define HAL_DIR_BACKWARD 0u

/* A target may implement hal_step() and hal_dir() as macros (plain pin
 * writes): define HAL_TARGET_PINS to a header that #defines them, e.g.
 * -DHAL_TARGET_PINS='"pic_pins.h"'. On the pic14 that saves the two calls per
 * motor and tick in the interrupt (about 8 words of code each, plus cycles)
 * and one level of the hardware stack. hal_led() may be a macro as well. */
#if defined(HAL_TARGET_PINS)
#include HAL_TARGET_PINS
#endif

/* Send one byte to the host (may wait while a transmit buffer is full). */
void hal_uart_tx(uint8_t b);

/* Drive the STEP input of one UCN5804B: motor 0 = left, 1 = right; level 0/1.
 * The driver steps on the rising edge; the caller keeps each level for at
 * least one tick (>= 200 us). hal_step(m, 0) is called every tick whether
 * STEP is high or not. */
#ifndef hal_step
void hal_step(uint8_t motor, uint8_t level);
#endif

/* Drive the DIRECTION input of one UCN5804B: level nonzero = forward (the
 * stepper passes 0 or 0x80). The caller changes it only while STEP is low and
 * at least one tick away from any STEP edge. */
#ifndef hal_dir
void hal_dir(uint8_t motor, uint8_t level);
#endif

/* The drivers' OUTPUT ENABLE (both UCN5804Bs): on nonzero = outputs driven,
 * 0 = released (coils off). Called from app_tick() (interrupt) and once from
 * stepper_init() before interrupts run; a pin macro on the PIC. */
#ifndef hal_enable
void hal_enable(uint8_t on);
#endif

/* Switch one of the two red LEDs (0 or 1). A target may make it a macro
 * too (HAL_TARGET_PINS): the callers pass constants. */
#ifndef hal_led
void hal_led(uint8_t led, uint8_t on);
#endif

#endif /* FUZZYTRACK_HAL_H */
