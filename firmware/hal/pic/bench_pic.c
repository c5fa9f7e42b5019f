/*
 * bench_pic.c - cycle-count bench firmware (built with BENCH=1 instead of
 * main_pic.c; `fuzzytrack firmware bench` runs it in gpsim).
 *
 * Each measurement is bracketed by calls to bench_begin() and bench_end();
 * gpsim breaks on both symbols and reads its cycle counter, and the host
 * subtracts the cost of an empty bracket (the first pair, id 0). Interrupts
 * stay off, so no tick lands inside a measurement. Measurement ids (the
 * argument of bench_begin, read from WREG/the stack by nobody: the host only
 * relies on the fixed order below; interrupts are on only for the last one):
 *
 *   0                 empty bracket (calibration)
 *   1 .. N            fis_eval_q() alone, one per bench_points[] entry
 *   N+1 .. 2N         crisp measurement frame: last byte (CRC) in + app_poll()
 *   2N+1 .. 3N        fuzzy measurement frame: last byte (CRC) in + app_poll()
 *   3N+1              rate frame: last byte (CRC) in + app_poll()
 *   3N+2 .. 3N+17     16 consecutive app_tick() calls after that rate frame
 *   3N+18             one proto_crc_byte() call (the per-byte CRC-8 cost)
 *   3N+19             fuzzy measurement frame on the worst input with the timer
 *                     interrupt running and both motors at full rate (every tick
 *                     that lands in it is counted)
 *
 * then bench_done() is called forever. Inside the frame measurements the host
 * also breaks on ctl_measurement() and stepper_set_targets() to split off
 * the controller's own share (fuzzytrack/pic/bench.py).
 */
#include "pic_board.h"
#include "pic_config.h"

#include "app.h"
#include "fuzzy_tables.h"
#include "hal.h"
#include "protocol.h"
#include "stepper.h"

#define BENCH_N_POINTS 10u

/* The input pair on which fis_eval_q() costs most: fuzzytrack/pic/bench.py
 * finds it over all 65,536 pairs (tests/fis_worst_pic.c) and passes it in;
 * the default is a pair whose two 4-bit cell fractions are 15 (all bits set:
 * the most shift-add steps). */
#ifndef BENCH_WORST_X
#define BENCH_WORST_X (-113)
#endif
#ifndef BENCH_WORST_BOX
#define BENCH_WORST_BOX 15u
#endif

/* (x_offset_q, box_size_q) spread over the input space: centre, the
 * forward band edges (+-28 codes = +-70 px), far left/right, the near/stop
 * and back zones (box 130..230, > 230) and "too small" (< 10); then the
 * worst case of fis_eval_q(). */
static const int8_t bench_x[BENCH_N_POINTS] = {0, 28, -28, 100, -100, 10, -60, 127, -128, BENCH_WORST_X};
static const uint8_t bench_box[BENCH_N_POINTS] = {60, 60, 60, 40, 100, 150, 240, 5, 255, BENCH_WORST_BOX};

/* Markers: never inlined (SDCC does not inline without `inline`), empty. */
void bench_begin(void)
{
}

void bench_end(void)
{
}

void bench_done(void)
{
}

/* CRC-8/SMBUS (poly 0x07, init 0, no reflection), PROTOCOL.md. */
static uint8_t bench_crc8(const uint8_t *p, uint8_t n)
{
    uint8_t crc = 0u;
    uint8_t i;
    while (n != 0u) {
        crc ^= *p;
        for (i = 0u; i < 8u; i++) {
            if ((crc & 0x80u) != 0u) {
                crc = (uint8_t)((uint8_t)(crc << 1) ^ 0x07u);
            } else {
                crc = (uint8_t)(crc << 1);
            }
        }
        p++;
        n--;
    }
    return crc;
}

static uint8_t frame[7];
static volatile int8_t bench_l;
static volatile int8_t bench_r;

/* Feed all but the last byte of an n-byte frame, then time the last byte
 * and the app_poll() that runs the controller and queues the reply. */
static void bench_frame(uint8_t n)
{
    uint8_t i;
    frame[n - 1u] = bench_crc8(&frame[1], (uint8_t)(n - 2u));
    for (i = 0u; i < (uint8_t)(n - 1u); i++) {
        app_rx_byte(frame[i]);
    }
    bench_begin();
    app_rx_byte(frame[n - 1u]);
    app_poll();
    bench_end();
    pic_tx_discard();
}

static void bench_measurements(uint8_t flags)
{
    uint8_t i;
    for (i = 0u; i < BENCH_N_POINTS; i++) {
        frame[0] = 0xA5u;
        frame[1] = 0x01u; /* measurement */
        frame[2] = i;     /* seq */
        frame[3] = flags;
        frame[4] = (uint8_t)bench_x[i];
        frame[5] = bench_box[i];
        bench_frame(7u);
    }
}

void main(void)
{
    uint8_t i;
    int8_t l;
    int8_t r;

    pic_board_init();
    app_init();

    bench_begin();
    bench_end();

    for (i = 0u; i < BENCH_N_POINTS; i++) {
        bench_begin();
        fis_eval_q(bench_x[i], bench_box[i]);
        bench_end();
        l = fis_out_q[FIS_OUT_LEFT_RATE];
        r = fis_out_q[FIS_OUT_RIGHT_RATE];
        bench_l = l;
        bench_r = r;
    }

    bench_measurements(0x01u); /* ball found, crisp */
    bench_measurements(0x03u); /* ball found, fuzzy */

    frame[0] = 0xA5u;
    frame[1] = 0x02u; /* rates */
    frame[2] = 0x77u;
    frame[3] = 127u;
    frame[4] = (uint8_t)(int8_t)-127;
    bench_frame(6u);

    for (i = 0u; i < 16u; i++) {
        bench_begin();
        app_tick();
        bench_end();
    }

    proto_crc = 0x5Au;
    bench_begin();
    proto_crc_byte(0xA5u);
    bench_end();
    bench_l = (int8_t)proto_crc;

    /* Both motors to full rate (127/127), interrupts on, wait for the ramp (254 ms)
     * to reach it, then one fuzzy frame on the worst input: what the update costs
     * in elapsed cycles while the ISR steps both motors at 1000 steps/s. */
    frame[0] = 0xA5u;
    frame[1] = 0x02u;
    frame[2] = 0x78u;
    frame[3] = 127u;
    frame[4] = 127u;
    frame[5] = bench_crc8(&frame[1], 4u);
    for (i = 0u; i < 6u; i++) {
        app_rx_byte(frame[i]);
    }
    app_poll();
    pic_tx_discard();
    pic_board_start();
    while (*(volatile uint8_t *)&step_mag_l != 127u || *(volatile uint8_t *)&step_mag_r != 127u) {
    }
    frame[0] = 0xA5u;
    frame[1] = 0x01u;
    frame[2] = 0x79u;
    frame[3] = 0x03u; /* ball found, fuzzy */
    frame[4] = (uint8_t)(int8_t)BENCH_WORST_X;
    frame[5] = BENCH_WORST_BOX;
    bench_frame(7u);
    PIC_GIE = 0;

    for (;;) {
        bench_done();
    }
}
