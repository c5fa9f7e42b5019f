/*
 * fis_worst_pic.c - gpsim harness: the cost of the PIC build of fis_eval_q()
 * on every one of the 65,536 input pairs, timed with Timer1
 * (fuzzytrack/pic/bench.py, fis_worst_case()).
 *
 * Timer1 at 1:1 from the instruction clock counts instruction cycles; it runs
 * from just before the call (argument passing included) to just after it, and
 * an empty bracket measured first is subtracted by the host. The harness keeps
 * the largest and smallest count and the input pair of the largest, stores them
 * in worst_*, best_* and cal_*, then loops in done(), where the host breaks and
 * reads them. Built with the firmware's PIC flags for the tables, like
 * fis_sum_pic.c.
 */
#include <stdint.h>

#include "fuzzy_tables.h"
#include "pic_board.h"
#include "pic_config.h"

volatile uint8_t worst_lo;
volatile uint8_t worst_hi;
volatile uint8_t worst_x;
volatile uint8_t worst_box;
volatile uint8_t best_lo;
volatile uint8_t best_hi;
volatile uint8_t cal_lo;

void done(void)
{
}

void main(void)
{
    uint8_t a = 0u;
    uint8_t b;
    uint16_t t;
    uint16_t worst = 0u;
    uint16_t best = 0xFFFFu;

    T1CON = 0x00; /* off, 1:1, internal clock (Fosc/4) */
    TMR1H = 0;
    TMR1L = 0;
    T1CONbits.TMR1ON = 1;
    T1CONbits.TMR1ON = 0;
    cal_lo = TMR1L;
    do {
        b = 0u;
        do {
            TMR1H = 0;
            TMR1L = 0;
            T1CONbits.TMR1ON = 1;
            fis_eval_q((int8_t)(a ^ 0x80u), b);
            T1CONbits.TMR1ON = 0;
            t = (uint16_t)((uint16_t)TMR1H << 8) | TMR1L;
            if (t > worst) {
                worst = t;
                worst_x = (uint8_t)(a ^ 0x80u);
                worst_box = b;
            }
            if (t < best) {
                best = t;
            }
            b++;
        } while (b != 0u);
        a++;
    } while (a != 0u);
    worst_lo = (uint8_t)worst;
    worst_hi = (uint8_t)(worst >> 8);
    best_lo = (uint8_t)best;
    best_hi = (uint8_t)(best >> 8);
    for (;;) {
        done();
    }
}
