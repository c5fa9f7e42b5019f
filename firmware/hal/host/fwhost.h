/*
 * fwhost.h - the firmware as a host shared library (libfwhost.so), for the
 * host unit tests and, through ctypes, the Python virtual robot.
 *
 * The "chip" is the portable firmware (firmware/src/) over a HAL that logs
 * every pin change; time passes only through fwhost_advance_ticks(), one
 * app_tick() per tick of 1/APP_TICK_HZ s (no time passes inside fwhost_rx;
 * a caller that models the 9600-baud line advances ~5.2 ticks per byte).
 */
#ifndef FUZZYTRACK_FWHOST_H
#define FUZZYTRACK_FWHOST_H

#include <stdint.h>

/* Agreed interface (robot side codes against these). */
void fwhost_reset(void);                             /* app_init, clear logs */
void fwhost_rx(const uint8_t *buf, uint16_t n);      /* app_rx_byte + app_poll per byte */
void fwhost_advance_ticks(uint32_t ticks);           /* app_tick + app_poll per tick */
uint32_t fwhost_tick_hz(void);
uint16_t fwhost_tx_read(uint8_t *buf, uint16_t cap); /* drain bytes the chip sent */
int32_t fwhost_position(uint8_t motor);              /* net steps, + when DIR = 1 */
uint32_t fwhost_pulses(uint8_t motor);               /* STEP rising edges */
int8_t fwhost_rate_q(uint8_t motor);                 /* applied (ramped) rate */

/* Extras for tests and models. */
int8_t fwhost_target_q(uint8_t motor);       /* target rate */
uint8_t fwhost_dir(uint8_t motor);           /* DIR pin level */
uint8_t fwhost_step_level(uint8_t motor);    /* STEP pin level */
uint8_t fwhost_led(uint8_t led);             /* LED level */
uint32_t fwhost_ticks(void);                 /* ticks since reset */
uint32_t fwhost_tx_pending(void);            /* bytes sent, not yet read */
uint8_t fwhost_enabled(void);                /* drivers' OUTPUT ENABLE: 1 = outputs driven */
uint32_t fwhost_enable_edges(void);          /* OUTPUT ENABLE changes since reset */
/* Pin-timing violations since reset: a STEP level that lasted less than one
 * tick, DIR changed in a tick with a STEP edge or while STEP was high, or a
 * STEP rising edge while the outputs were released. */
uint32_t fwhost_timing_violations(void);
/* Configuration, for checking robot/stepgen.py against the build. */
uint32_t fwhost_config_modulus(void);        /* phase accumulator modulus */
uint32_t fwhost_config_ramp_ticks(void);
uint32_t fwhost_config_watchdog_ramp_ticks(void);
uint32_t fwhost_config_frame_timeout_ramp_ticks(void);
uint32_t fwhost_config_oe_idle_ramp_ticks(void);

#endif /* FUZZYTRACK_FWHOST_H */
