/*
 * config.h - the firmware's tunable constants, in one place.
 *
 * Everything time-related counts ticks of the timer interrupt (app_tick at
 * APP_TICK_HZ). robot/stepgen.py mirrors these values; tests/firmware/
 * test_host.py checks them against the host build (fwhost_config_*()).
 */
#ifndef FUZZYTRACK_CONFIG_H
#define FUZZYTRACK_CONFIG_H

/* Timer tick: 5000 Hz. At 20 MHz the instruction clock is 5 MHz, so one tick
 * is 1000 instruction cycles, an exact Timer2 period (prescale 4, PR2 = 249)
 * on both the 16F877A and the 18F4550. Why 5 kHz:
 *  - the STEP pulse lasts one tick (200 us) and at the maximum rate (1000
 *    steps/s) pulses are 5 ticks apart, so pulse timing is set by the tick,
 *    not by instruction timing, and meets the UCN5804B's 3 us minimum pulse
 *    width 66 times over;
 *  - the accumulator puts each step on the tick grid, so a step is late by
 *    at most one tick, 200 us (20 % of the 1 ms step period at the maximum
 *    rate, proportionally less below it); a 2 kHz tick would make it 500 us
 *    (50 %), enough to shake a stepper at speed;
 *  - a faster tick costs the pic14 dearly: its interrupt entry and exit
 *    alone (context save, STK00..03 save in hal_pic.c) take tens of cycles,
 *    and the tick must leave the main loop time for the fuzzy update
 *    (<= 1,500 cycles) well inside one UART byte time (1.04 ms = 5,200
 *    cycles at 9600 baud). */
#define APP_TICK_HZ 5000u

/* Maximum step rate (steps/s) at rate code 127, and the phase accumulator
 * that produces it. Every tick the accumulator adds the applied rate
 * magnitude |q| (0..127) to a phase in [0, STEP_MODULUS) and steps when the
 * phase reaches STEP_MODULUS (subtracting it), so the rate at code q is
 *     f(q) = q * APP_TICK_HZ / STEP_MODULUS  steps/s,
 * exactly q / 127 * STEP_MAX_HZ when STEP_MODULUS = 127 * APP_TICK_HZ /
 * STEP_MAX_HZ is an integer: 127 * 5000 / 1000 = 635 for the defaults, so
 * f(127) = 1000.0 steps/s, one code = 7.874 steps/s. STEP_MODULUS >= 254
 * (STEP_MAX_HZ <= APP_TICK_HZ / 2) guarantees a low tick between two pulses.
 *
 * On the chip the phase is kept as two bytes offset by STEP_PHASE_OFFSET
 * (stored = phase + 256 * STEP_PHASE_HI - STEP_MODULUS), so "phase >=
 * STEP_MODULUS" is the one-byte test "high byte == STEP_PHASE_HI" and no
 * 16-bit arithmetic or multiplication runs in the interrupt. */
#define STEP_MAX_HZ 1000UL
#define STEP_MODULUS ((127UL * (unsigned long)APP_TICK_HZ + STEP_MAX_HZ / 2UL) / STEP_MAX_HZ)
#define STEP_PHASE_HI ((STEP_MODULUS + 255UL) / 256UL)
#define STEP_PHASE_OFFSET (256UL * STEP_PHASE_HI - STEP_MODULUS)

/* Acceleration limit: the applied rate moves toward the target by one code
 * every STEP_RAMP_TICKS ticks (2 ms), i.e. 0 -> full scale in 254 ms:
 *     a = STEP_MAX_HZ / 127 * APP_TICK_HZ / STEP_RAMP_TICKS
 *       = 7.874 steps/s per code * 500 codes/s = 3,937 steps/s^2. */
#define STEP_RAMP_TICKS 10u

/* The link watchdog and the frame timeout count ramp ticks (one every
 * STEP_RAMP_TICKS ticks = 2 ms), so the interrupt needs no second divider
 * and every counter is one byte. A timeout of N ramp ticks expires on the
 * N-th ramp tick after the event that started it, i.e. between
 * (N - 1) * 2 ms and N * 2 ms later; the counts are chosen so that the
 * protocol's limits are always respected:
 *   watchdog: 251 ramp ticks -> the motors stop 500..502 ms after the last
 *             valid byte or frame ("no valid byte or frame for 500 ms");
 *   frame:     11 ramp ticks -> a frame is abandoned 20..22 ms after its
 *             sync byte, so every frame completed within 20 ms is accepted. */
#define WATCHDOG_RAMP_TICKS 251u
#define FRAME_TIMEOUT_RAMP_TICKS 11u

/* Drivers' outputs (UCN5804B OUTPUT ENABLE): released when both targets are
 * zero and both motors have stood still for OE_IDLE_RAMP_TICKS ramp ticks
 * (1..255; 250 -> 498..500 ms), so the coils do not stay energised at
 * standstill; released at once (at the first ramp tick at standstill) after a
 * watchdog stop; enabled again when a motor starts, >= 107 ticks (21.4 ms)
 * before its first step. Lower it for less heat, raise it where the robot
 * must hold its position against a slope between commands. */
#ifndef OE_IDLE_RAMP_TICKS
#define OE_IDLE_RAMP_TICKS 250u
#endif

#endif /* FUZZYTRACK_CONFIG_H */
