/*
 * watchdog.h - the link watchdog (firmware/PROTOCOL.md, "Link watchdog").
 *
 * The timer interrupt counts ramp ticks (2 ms) in wd_count; the main loop
 * kicks it on every valid legacy byte or frame by clearing that byte (one
 * instruction, so atomic against the interrupt), before it writes the new
 * stepper targets: a timeout landing between the two cannot then zero the
 * fresh targets. On the WATCHDOG_RAMP_TICKS-th ramp tick without a kick
 * (500..502 ms, config.h) the interrupt sets both targets to 0 (the
 * acceleration limit still applies), asks for the drivers' outputs to be
 * released as soon as both motors stand still (step_oe_idle = 1, stepper.h)
 * and counts an event in wd_events; it trips once per silence, also after
 * reset when nothing arrives. In framed-only mode legacy bytes are dropped,
 * so only a valid frame kicks it.
 */
#ifndef FUZZYTRACK_WATCHDOG_H
#define FUZZYTRACK_WATCHDOG_H

#include <stdint.h>

#include "config.h"
#include "fw_ram.h"

/* Shared with the interrupt, so volatile: the compiler keeps every access and
 * their order against the (volatile) stepper targets, so "kick, then write
 * the targets" holds whatever is inlined. Each is one byte: one load or one
 * store, atomic against the interrupt. */
FW_AT(FW_RAM_WD_COUNT) extern volatile uint8_t wd_count;   /* ISR: ramp ticks since the last kick, saturates at the limit */
FW_AT(FW_RAM_WD_EVENTS) extern volatile uint8_t wd_events; /* ISR: timeouts since reset, wraps; the main loop reads it */

/* Before interrupts run: no timeout so far, armed from now. */
#define WATCHDOG_INIT() \
    do { \
        wd_count = 0u; \
        wd_events = 0u; \
    } while (0)

/* Main loop: a valid byte or frame arrived. */
#define WATCHDOG_KICK() (wd_count = 0u)

/* ISR, once per ramp tick: count and trip (a macro for the stack budget,
 * see stepper.h). */
#define WATCHDOG_RAMP_TICK() \
    do { \
        if (wd_count != WATCHDOG_RAMP_TICKS) { \
            wd_count++; \
            if (wd_count == WATCHDOG_RAMP_TICKS) { \
                step_tgt_l = 0; \
                step_tgt_r = 0; \
                step_oe_idle = 1u; /* outputs off once both are at standstill */ \
                wd_events++; \
            } \
        } \
    } while (0)

#endif /* FUZZYTRACK_WATCHDOG_H */
