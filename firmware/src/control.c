/*
 * control.c - crisp rule on the chip, letter rates, fuzzy dispatch.
 */
#include "control.h"

#include "fuzzy_tables.h"
#include "protocol.h"

FW_AT(FW_RAM_CTL_COMMAND) uint8_t ctl_command;
FW_AT(FW_RAM_CTL_LEFT_Q) int8_t ctl_left_q;
FW_AT(FW_RAM_CTL_RIGHT_Q) int8_t ctl_right_q;

uint8_t ctl_letter(void)
{
    /* The rates as assignments to globals (no table, no locals): the
     * smallest code SDCC makes for the pic14. */
    ctl_left_q = 0;
    ctl_right_q = 0;
    if (ctl_command == PROTO_CMD_SEARCH) {
        ctl_left_q = CTL_RATE_SEARCH;
        ctl_right_q = -CTL_RATE_SEARCH;
    } else if (ctl_command == PROTO_CMD_FORWARD) {
        ctl_left_q = CTL_RATE_FORWARD;
        ctl_right_q = CTL_RATE_FORWARD;
    } else if (ctl_command == PROTO_CMD_BACK) {
        ctl_left_q = CTL_RATE_BACK;
        ctl_right_q = CTL_RATE_BACK;
    } else if (ctl_command == PROTO_CMD_LEFT) {
        ctl_left_q = -CTL_RATE_TURN;
        ctl_right_q = CTL_RATE_TURN;
    } else if (ctl_command == PROTO_CMD_RIGHT) {
        ctl_left_q = CTL_RATE_TURN;
        ctl_right_q = -CTL_RATE_TURN;
    } else if (ctl_command != PROTO_CMD_STOP) {
        /* Not a command: nothing is applied (the caller drops the byte). */
        return 0u;
    }
    return 1u;
}

/* The paper's crisp rule on the frame's wire codes; returns the letter. */
static uint8_t ctl_crisp(void)
{
    /* Box size first, as in the paper's flowchart (Fig. 9): a close ball
     * stops the robot even off centre. */
    if (proto_arg2 < CTL_BOX_MIN_Q) {
        return PROTO_CMD_SEARCH;
    }
    if (proto_arg2 > CTL_BOX_STOP_MAX_Q) {
        return PROTO_CMD_BACK;
    }
    if (proto_arg2 >= CTL_BOX_STOP_MIN_Q) {
        return PROTO_CMD_STOP;
    }
    /* |x| <= 28 as one unsigned compare: x + 28 in 0..56. */
    if ((uint8_t)(proto_arg1 + (uint8_t)CTL_X_BAND_Q) <= (uint8_t)(2 * CTL_X_BAND_Q)) {
        return PROTO_CMD_FORWARD;
    }
    if ((proto_arg1 & 0x80u) != 0u) {
        return PROTO_CMD_LEFT;
    }
    return PROTO_CMD_RIGHT;
}

/* ctl_left_q/ctl_right_q hold rates from a rate frame or fis_eval: clamp -128
 * to -127 and apply them without a letter. A macro, not a function: on the
 * PIC18 the call and SDCC's frame for it cost about 10 of the fuzzy update's
 * cycles (firmware/README.md, Resources). */
#define CTL_APPLY_RATES() \
    do { \
        ctl_command = PROTO_CMD_NONE; \
        if (ctl_left_q == -128) { \
            ctl_left_q = -127; \
        } \
        if (ctl_right_q == -128) { \
            ctl_right_q = -127; \
        } \
    } while (0)

void ctl_rates(void)
{
    ctl_left_q = (int8_t)proto_arg0;
    ctl_right_q = (int8_t)proto_arg1;
    CTL_APPLY_RATES();
}

uint8_t ctl_measurement(void)
{
    /* Bits other than 0 and 1 are reserved (sent as 0) and ignored here. */
    if ((proto_arg0 & PROTO_MFLAG_FOUND) == 0u) {
        ctl_command = PROTO_CMD_SEARCH;
        (void)ctl_letter();
        return 0u;
    }
    if ((proto_arg0 & PROTO_MFLAG_FUZZY) != 0u) {
        fis_eval_q((int8_t)proto_arg1, proto_arg2);
        ctl_left_q = fis_out_q[FIS_OUT_LEFT_RATE];
        ctl_right_q = fis_out_q[FIS_OUT_RIGHT_RATE];
        CTL_APPLY_RATES();
        return (uint8_t)(PROTO_RFLAG_FOUND | PROTO_RFLAG_FUZZY);
    }
    ctl_command = ctl_crisp();
    (void)ctl_letter();
    return PROTO_RFLAG_FOUND;
}
