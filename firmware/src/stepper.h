/*
 * stepper.h - timer-driven step-rate generator for the two UCN5804B drivers.
 *
 * Per motor, every tick (APP_TICK_HZ):
 *   1. STEP low (it was raised at most one tick ago: pulse = one tick, 200 us).
 *   2. On every STEP_RAMP_TICKS-th tick the applied rate moves one code toward
 *      the target (the acceleration limit), through 0 when the sign changes.
 *      Starting from standstill it first sets DIR (1 = forward) and clears the
 *      phase, so the first step comes >= 107 ticks (21.4 ms) later and DIR
 *      never changes near a STEP edge (>= 10 ticks after the last one).
 *   3. phase += |rate|; when phase >= STEP_MODULUS: phase -= STEP_MODULUS and
 *      STEP high. Steps/s at rate code q: q * APP_TICK_HZ / STEP_MODULUS.
 *
 * robot/stepgen.py is a step-for-step Python model of this and of the time
 * base in app.c.
 *
 * Representation, chosen for SDCC's pic14 code (single-byte globals, no
 * 16-bit arithmetic, no multiply): the rate is a magnitude byte plus a sign
 * byte (0x00 forward, 0x80 backward); the phase is two bytes holding
 * phase + STEP_PHASE_OFFSET (config.h), so the step test is one compare of
 * the high byte. Targets are signed bytes (-127..127): one byte, so the main
 * loop's write is atomic.
 *
 * The per-tick work is the macro STEPPER_TICK(), expanded inside app_tick():
 * a function call from the ISR would take one more of the PIC16F877A's 8
 * hardware stack levels (firmware/README.md, "Stack budget").
 */
#ifndef FUZZYTRACK_STEPPER_H
#define FUZZYTRACK_STEPPER_H

#include <stdint.h>

#include "config.h"
#include "fw_ram.h"
#include "hal.h"

/* A low tick between pulses needs STEP_MODULUS >= 2 * 127. */
typedef char stepper_check_modulus[(STEP_MODULUS >= 254UL && STEP_MODULUS <= 32767UL) ? 1 : -1];

#define STEP_SIGN 0x80u

/* Targets, -127..127 (callers never write -128): written by the main loop,
 * zeroed by the watchdog in the ISR. */
FW_AT(FW_RAM_STEP_TGT_L) extern volatile int8_t step_tgt_l;
FW_AT(FW_RAM_STEP_TGT_R) extern volatile int8_t step_tgt_r;

/* ISR-owned state; the main loop only reads it (host tests, fwhost). */
FW_AT(FW_RAM_STEP_MAG_L) extern uint8_t step_mag_l; /* |applied rate|, 0..127 */
FW_AT(FW_RAM_STEP_MAG_R) extern uint8_t step_mag_r;
FW_AT(FW_RAM_STEP_NEG_L) extern uint8_t step_neg_l; /* STEP_SIGN when running backward */
FW_AT(FW_RAM_STEP_NEG_R) extern uint8_t step_neg_r;
FW_AT(FW_RAM_STEP_LO_L) extern uint8_t step_lo_l; /* phase + STEP_PHASE_OFFSET, low and high byte */
FW_AT(FW_RAM_STEP_HI_L) extern uint8_t step_hi_l;
FW_AT(FW_RAM_STEP_LO_R) extern uint8_t step_lo_r;
FW_AT(FW_RAM_STEP_HI_R) extern uint8_t step_hi_r;
FW_AT(FW_RAM_STEP_RAMP_DIV) extern uint8_t step_ramp_div; /* ticks to the next ramp step */
FW_AT(FW_RAM_STEP_TMP) extern uint8_t step_tmp;           /* ISR scratch */
/* Ramp ticks left before the drivers' outputs are released (0: released or
 * releasing); ISR-owned, the watchdog (same ISR) sets it to 1. */
FW_AT(FW_RAM_STEP_OE_IDLE) extern uint8_t step_oe_idle;

typedef char stepper_check_oe_idle[(OE_IDLE_RAMP_TICKS >= 1u && OE_IDLE_RAMP_TICKS <= 255u) ? 1 : -1];

/* Zero all state, STEP low, DIR forward (before interrupts run). */
void stepper_init(void);

/* Set both targets (main loop); -127..127 (the controller never gives -128). */
void stepper_set_targets(int8_t left_rate_q, int8_t right_rate_q);

/* One motor's tick. RAMP is a byte that is 0 on ramp ticks. step_tmp holds
 * the raw target, then the magnitude to ramp toward. */
#define STEPPER_MOTOR_TICK(MOTOR, LO, HI, MAG, NEG, TARGET, RAMP) \
    do { \
        hal_step((MOTOR), 0u); \
        if ((RAMP) == 0u) { \
            step_tmp = (uint8_t)(TARGET); \
            if ((MAG) == 0u) { \
                /* Standstill: take the target's direction and start. */ \
                (NEG) = step_tmp; \
                (NEG) &= STEP_SIGN; \
                if (step_tmp != 0u) { \
                    /* Outputs on first: the first step is >= 107 ticks away. */ \
                    hal_enable(1u); \
                    (LO) = (uint8_t)STEP_PHASE_OFFSET; \
                    (HI) = 0u; \
                    (MAG) = 1u; \
                    if ((NEG) != 0u) { \
                        hal_dir((MOTOR), HAL_DIR_BACKWARD); \
                    } else { \
                        hal_dir((MOTOR), HAL_DIR_FORWARD); \
                    } \
                } \
            } else { \
                /* The target's magnitude in the running direction; a \
                 * target the other way (negative here) means: slow down \
                 * toward 0 first. (-128 never comes: callers clamp.) */ \
                if ((NEG) != 0u) { \
                    step_tmp = (uint8_t)(0u - step_tmp); \
                } \
                if (step_tmp >= STEP_SIGN) { \
                    step_tmp = 0u; \
                } \
                if ((MAG) < step_tmp) { \
                    (MAG)++; \
                } else if ((MAG) != step_tmp) { \
                    (MAG)--; \
                } \
            } \
        } \
        (LO) += (MAG); \
        if ((LO) < (MAG)) { \
            (HI)++; \
        } \
        if ((HI) == (uint8_t)STEP_PHASE_HI) { \
            (HI) = 0u; \
            (LO) += (uint8_t)STEP_PHASE_OFFSET; \
            if ((LO) < (uint8_t)STEP_PHASE_OFFSET) { \
                (HI) = 1u; \
            } \
            hal_step((MOTOR), 1u); \
        } \
    } while (0)

/* Both motors' tick (interrupt context). step_ramp_div is 0 during the
 * ramp tick's work; the caller reloads it (app_tick, which also runs its slow
 * time base on ramp ticks). */
#define STEPPER_TICK() \
    do { \
        step_ramp_div--; \
        STEPPER_MOTOR_TICK(HAL_MOTOR_LEFT, step_lo_l, step_hi_l, step_mag_l, step_neg_l, step_tgt_l, \
                           step_ramp_div); \
        STEPPER_MOTOR_TICK(HAL_MOTOR_RIGHT, step_lo_r, step_hi_r, step_mag_r, step_neg_r, step_tgt_r, \
                           step_ramp_div); \
    } while (0)

/* Once per ramp tick, after the watchdog (interrupt context): release the
 * drivers' outputs when both targets have been zero with both motors at
 * standstill for OE_IDLE_RAMP_TICKS ramp ticks (config.h), or at the first
 * such ramp tick after a watchdog stop (step_oe_idle = 1). A nonzero target
 * reloads the timer; the start of a motor enables the outputs again. */
#define STEPPER_OE_RAMP_TICK() \
    do { \
        if (step_tgt_l != 0 || step_tgt_r != 0) { \
            step_oe_idle = OE_IDLE_RAMP_TICKS; \
        } else if (step_oe_idle != 0u) { \
            step_tmp = step_mag_l; \
            step_tmp |= step_mag_r; \
            if (step_tmp == 0u) { \
                step_oe_idle--; \
                if (step_oe_idle == 0u) { \
                    hal_enable(0u); \
                } \
            } \
        } \
    } while (0)

#endif /* FUZZYTRACK_STEPPER_H */
