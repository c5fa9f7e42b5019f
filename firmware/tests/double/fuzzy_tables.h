/*
 * tests/double/fuzzy_tables.h - TEST-ONLY stand-in for the generated
 * fuzzy_tables.h, on the host include path only when no generated tables
 * exist (firmware/Makefile, FIS_KIND=double), so the firmware compiles
 * against one interface: the names codegen.emit_c writes. It declares the
 * subset the firmware and the double (tests/fis_eval_double.c) use;
 * tests/firmware/test_host.py checks it against firmware/generated/fuzzy_tables.h.
 */
#ifndef FUZZY_TABLES_H
#define FUZZY_TABLES_H

#include <stdint.h>

#define FIS_N_OUTPUTS 2u
#define FIS_OUT_LEFT_RATE 0u
#define FIS_OUT_RIGHT_RATE 1u

extern int8_t fis_out_q[FIS_N_OUTPUTS];

void fis_eval_q(int8_t x_offset_q, uint8_t box_size_q);
void fis_eval(int8_t x_offset_q, uint8_t box_size_q, int8_t *left_rate_q, int8_t *right_rate_q);

#endif /* FUZZY_TABLES_H */
