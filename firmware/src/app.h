/*
 * app.h - the portable firmware: what the PIC main loop and timer interrupt
 * (firmware/hal/pic/) and the host library (firmware/hal/host/) call.
 *
 * Contexts:
 *   app_init()     once, before the timer interrupt runs;
 *   app_rx_byte()  main loop, for each received UART byte, in order; the
 *                  byte that completes a legacy command or a valid frame
 *                  runs the controller, sets the stepper targets and queues
 *                  the status reply (hal_uart_tx) before it returns;
 *   app_poll()     main loop, as often as possible: abandons a frame that
 *                  timed out even when no further byte arrives, and drives
 *                  LED 1 from the watchdog;
 *   app_tick()     timer interrupt at APP_TICK_HZ (the PIC's interrupt expands
 *                  its body, APP_TICK(), in place).
 * (The controller runs inside app_rx_byte rather than app_poll to save one
 * level of the PIC16F877A's 8-level hardware stack; see app.c.)
 */
#ifndef FUZZYTRACK_APP_H
#define FUZZYTRACK_APP_H

#include <stdint.h>

#include "config.h" /* APP_TICK_HZ (5000) and the other constants */
#include "fw_ram.h"

void app_init(void);
void app_rx_byte(uint8_t b);
void app_tick(void);
void app_poll(void);

/* Ramp ticks (2 ms) since the current frame's sync byte, and since the last
 * received byte, saturating at 255: the ISR counts, the main loop clears.
 * volatile: shared with the interrupt, so every access is a real load or
 * store in program order. */
FW_AT(FW_RAM_APP_FRAME_AGE) extern volatile uint8_t app_frame_age;
FW_AT(FW_RAM_APP_RX_IDLE) extern volatile uint8_t app_rx_idle;

/* The work of one tick, app_tick()'s body, as a macro so that the PIC's
 * interrupt expands it in place (hal_pic.c): no call, so on the pic14 no
 * hardware stack level and no call/return, and on the pic16 none of the
 * context SDCC saves around a call from an interrupt (the function's frame
 * pointer, PROD, PCLATH/U): the interrupt's path is its own code only. Needs
 * stepper.h and watchdog.h (which define the macros it expands). */
#define APP_TICK() \
    do { \
        STEPPER_TICK(); \
        if (step_ramp_div == 0u) { \
            /* Ramp tick (every 2 ms): reload, then the slow time base. */ \
            step_ramp_div = STEP_RAMP_TICKS; \
            if (app_frame_age != 0xFFu) { \
                app_frame_age++; \
            } \
            if (app_rx_idle != 0xFFu) { \
                app_rx_idle++; \
            } \
            WATCHDOG_RAMP_TICK(); \
            STEPPER_OE_RAMP_TICK(); \
        } \
    } while (0)

#endif /* FUZZYTRACK_APP_H */
