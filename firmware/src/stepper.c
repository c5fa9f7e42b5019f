/*
 * stepper.c - state of the step-rate generator (the per-tick code is the
 * STEPPER_TICK() macro in stepper.h, expanded in app_tick()).
 */
#include "stepper.h"

FW_AT(FW_RAM_STEP_TGT_L) volatile int8_t step_tgt_l;
FW_AT(FW_RAM_STEP_TGT_R) volatile int8_t step_tgt_r;
FW_AT(FW_RAM_STEP_MAG_L) uint8_t step_mag_l;
FW_AT(FW_RAM_STEP_MAG_R) uint8_t step_mag_r;
FW_AT(FW_RAM_STEP_NEG_L) uint8_t step_neg_l;
FW_AT(FW_RAM_STEP_NEG_R) uint8_t step_neg_r;
FW_AT(FW_RAM_STEP_LO_L) uint8_t step_lo_l;
FW_AT(FW_RAM_STEP_HI_L) uint8_t step_hi_l;
FW_AT(FW_RAM_STEP_LO_R) uint8_t step_lo_r;
FW_AT(FW_RAM_STEP_HI_R) uint8_t step_hi_r;
FW_AT(FW_RAM_STEP_RAMP_DIV) uint8_t step_ramp_div;
FW_AT(FW_RAM_STEP_TMP) uint8_t step_tmp;
FW_AT(FW_RAM_STEP_OE_IDLE) uint8_t step_oe_idle;

void stepper_init(void)
{
    step_tgt_l = 0;
    step_tgt_r = 0;
    step_mag_l = 0u;
    step_mag_r = 0u;
    step_neg_l = 0u;
    step_neg_r = 0u;
    step_ramp_div = STEP_RAMP_TICKS;
    step_oe_idle = 0u;
    /* Outputs off until a motor starts (the board keeps them off through
     * reset with a pull-up, hal/pic/pic_board.h). */
    hal_enable(0u);
    /* The phase bytes are set when a motor starts. */
    hal_step(HAL_MOTOR_LEFT, 0u);
    hal_step(HAL_MOTOR_RIGHT, 0u);
    hal_dir(HAL_MOTOR_LEFT, HAL_DIR_FORWARD);
    hal_dir(HAL_MOTOR_RIGHT, HAL_DIR_FORWARD);
}

void stepper_set_targets(int8_t left_rate_q, int8_t right_rate_q)
{
    step_tgt_l = left_rate_q;
    step_tgt_r = right_rate_q;
}
