/*
 * fis_eval_double.c - TEST-ONLY stand-in for the generated fis_eval(), linked
 * by the host build when no generated tables exist (firmware/Makefile). It is
 * not a fuzzy controller: a fixed, easily predicted map, so the host tests
 * can check the fuzzy dispatch path (flags, command 0x00, -128 clamping).
 *   left  = clamp(x_offset_q + (box_size_q >> 2) - 32, -128, 127)
 *   right = clamp(-x_offset_q + (box_size_q >> 2) - 32, -128, 127)
 * tests/test_fw.c has the same formula (fis_double_expected).
 */
#include "fuzzy_tables.h"

static int8_t fis_double_clamp(int16_t v)
{
    if (v > 127) {
        return 127;
    }
    if (v < -128) {
        return -128;
    }
    return (int8_t)v;
}

int8_t fis_out_q[FIS_N_OUTPUTS];

void fis_eval_q(int8_t x_offset_q, uint8_t box_size_q)
{
    int16_t base = (int16_t)((int16_t)(box_size_q >> 2) - 32);

    fis_out_q[FIS_OUT_LEFT_RATE] = fis_double_clamp((int16_t)(x_offset_q + base));
    fis_out_q[FIS_OUT_RIGHT_RATE] = fis_double_clamp((int16_t)(-x_offset_q + base));
}

void fis_eval(int8_t x_offset_q, uint8_t box_size_q, int8_t *left_rate_q, int8_t *right_rate_q)
{
    fis_eval_q(x_offset_q, box_size_q);
    *left_rate_q = fis_out_q[FIS_OUT_LEFT_RATE];
    *right_rate_q = fis_out_q[FIS_OUT_RIGHT_RATE];
}
