/*
 * hal_host.c - hal.h on the host: every call is logged (pin levels, STEP
 * edges with the tick they happened in, bytes sent), and fwhost.h drives the
 * firmware. Not for the PIC.
 */
#include <stdlib.h>
#include <string.h>

#include "app.h"
#include "fwhost.h"
#include "hal.h"
#include "stepper.h"

#define FWHOST_NO_TICK 0xFFFFFFFFu

typedef struct {
    uint8_t step;
    uint8_t dir;
    uint32_t pulses;
    int32_t position;
    uint32_t step_edge_tick; /* tick of the last STEP edge */
    uint32_t dir_edge_tick;  /* tick of the last DIR change */
} fwhost_motor_t;

static fwhost_motor_t motors[2];
static uint8_t leds[2];
static uint8_t enabled;
static uint32_t enable_edges;
static uint32_t ticks;
static uint32_t violations;
static uint8_t *tx_buf;
static uint32_t tx_len;
static uint32_t tx_cap;
static uint32_t tx_pos;

static fwhost_motor_t *motor_of(uint8_t motor)
{
    return &motors[motor != 0u ? 1 : 0];
}

void hal_uart_tx(uint8_t b)
{
    if (tx_len == tx_cap) {
        uint32_t cap = tx_cap != 0u ? tx_cap * 2u : 256u;
        uint8_t *p = (uint8_t *)realloc(tx_buf, cap);
        if (p == NULL) {
            abort(); /* never lose a byte silently */
        }
        tx_buf = p;
        tx_cap = cap;
    }
    tx_buf[tx_len++] = b;
}

void hal_step(uint8_t motor, uint8_t level)
{
    fwhost_motor_t *m = motor_of(motor);
    uint8_t lv = (uint8_t)(level != 0u);

    if (lv == m->step) {
        return;
    }
    if (m->step_edge_tick == ticks || m->dir_edge_tick == ticks) {
        violations++;
    }
    m->step = lv;
    m->step_edge_tick = ticks;
    if (lv != 0u && enabled == 0u) {
        violations++; /* a step the released driver would not make */
    }
    if (lv != 0u) {
        m->pulses++;
        m->position += m->dir != 0u ? 1 : -1;
    }
}

void hal_dir(uint8_t motor, uint8_t level)
{
    fwhost_motor_t *m = motor_of(motor);
    uint8_t lv = (uint8_t)(level != 0u);

    if (lv == m->dir) {
        return;
    }
    if (m->step != 0u || m->step_edge_tick == ticks) {
        violations++;
    }
    m->dir = lv;
    m->dir_edge_tick = ticks;
}

void hal_enable(uint8_t on)
{
    uint8_t lv = (uint8_t)(on != 0u);

    if (lv != enabled) {
        enable_edges++;
    }
    enabled = lv;
}

void hal_led(uint8_t led, uint8_t on)
{
    leds[led != 0u ? 1 : 0] = (uint8_t)(on != 0u);
}

void fwhost_reset(void)
{
    memset(motors, 0, sizeof motors);
    motors[0].step_edge_tick = FWHOST_NO_TICK;
    motors[1].step_edge_tick = FWHOST_NO_TICK;
    motors[0].dir_edge_tick = FWHOST_NO_TICK;
    motors[1].dir_edge_tick = FWHOST_NO_TICK;
    leds[0] = 0u;
    leds[1] = 0u;
    enabled = 1u; /* as if floating high-active: app_init must release it */
    ticks = 0u;
    tx_len = 0u;
    tx_pos = 0u;
    app_init();
    /* app_init's own pin set-up is not a timing event. */
    violations = 0u;
    enable_edges = 0u;
    motors[0].dir_edge_tick = FWHOST_NO_TICK;
    motors[1].dir_edge_tick = FWHOST_NO_TICK;
    motors[0].step_edge_tick = FWHOST_NO_TICK;
    motors[1].step_edge_tick = FWHOST_NO_TICK;
}

void fwhost_rx(const uint8_t *buf, uint16_t n)
{
    uint16_t i;

    for (i = 0u; i < n; i++) {
        app_rx_byte(buf[i]);
        app_poll();
    }
}

void fwhost_advance_ticks(uint32_t n)
{
    uint32_t i;

    for (i = 0u; i < n; i++) {
        ticks++;
        app_tick();
        app_poll();
    }
}

uint32_t fwhost_tick_hz(void)
{
    return APP_TICK_HZ;
}

uint16_t fwhost_tx_read(uint8_t *buf, uint16_t cap)
{
    uint32_t n = tx_len - tx_pos;

    if (n > cap) {
        n = cap;
    }
    if (n != 0u) {
        memcpy(buf, tx_buf + tx_pos, n);
    }
    tx_pos += n;
    if (tx_pos == tx_len) {
        tx_pos = 0u;
        tx_len = 0u;
    }
    return (uint16_t)n;
}

uint32_t fwhost_tx_pending(void)
{
    return tx_len - tx_pos;
}

int32_t fwhost_position(uint8_t motor)
{
    return motor_of(motor)->position;
}

uint32_t fwhost_pulses(uint8_t motor)
{
    return motor_of(motor)->pulses;
}

static int8_t sm_to_signed(uint8_t sign, uint8_t mag)
{
    return sign != 0u ? (int8_t)-(int)mag : (int8_t)mag;
}

int8_t fwhost_rate_q(uint8_t motor)
{
    if (motor != 0u) {
        return sm_to_signed(step_neg_r, step_mag_r);
    }
    return sm_to_signed(step_neg_l, step_mag_l);
}

int8_t fwhost_target_q(uint8_t motor)
{
    return motor != 0u ? step_tgt_r : step_tgt_l;
}

uint8_t fwhost_dir(uint8_t motor)
{
    return motor_of(motor)->dir;
}

uint8_t fwhost_step_level(uint8_t motor)
{
    return motor_of(motor)->step;
}

uint8_t fwhost_led(uint8_t led)
{
    return leds[led != 0u ? 1 : 0];
}

uint8_t fwhost_enabled(void)
{
    return enabled;
}

uint32_t fwhost_enable_edges(void)
{
    return enable_edges;
}

uint32_t fwhost_ticks(void)
{
    return ticks;
}

uint32_t fwhost_timing_violations(void)
{
    return violations;
}

uint32_t fwhost_config_modulus(void)
{
    return STEP_MODULUS;
}

uint32_t fwhost_config_ramp_ticks(void)
{
    return STEP_RAMP_TICKS;
}

uint32_t fwhost_config_watchdog_ramp_ticks(void)
{
    return WATCHDOG_RAMP_TICKS;
}

uint32_t fwhost_config_frame_timeout_ramp_ticks(void)
{
    return FRAME_TIMEOUT_RAMP_TICKS;
}

uint32_t fwhost_config_oe_idle_ramp_ticks(void)
{
    return OE_IDLE_RAMP_TICKS;
}
