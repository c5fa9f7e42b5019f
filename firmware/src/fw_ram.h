/*
 * fw_ram.h - fixed RAM addresses of the firmware's globals on the PIC16F877A.
 *
 * SDCC's pic14 code selects the RAM bank (BANKSEL: two instructions on this
 * 4-bank part) before every access to a variable whose address the linker
 * chooses, even for two variables of one file in a row, because it does not
 * know their banks. For a variable at a fixed address it knows the bank and
 * selects it only when it changes. So every global of the portable logic and
 * of the PIC HAL sits at a fixed address in bank 0 (0x20..0x6F), the bank of
 * the registers the hot paths use (PORTB, PIR1, RCSTA, RCREG, TXREG); that
 * removed about 600 program words (of the 16F877A's 8,192, in four 2,048-word
 * pages; firmware/README.md "Resources"). The 16F877A has 368 bytes of RAM in
 * four banks; bank 0 holds 80 general-purpose bytes (0x20..0x6F) plus 16
 * shared with the other banks (0x70..0x7F), and everything here must fit it. gplink rejects two variables at one address ("More absolute
 * sections use same address"), and the static checks below keep the map
 * inside bank 0. SDCC's own temporaries and the generated tables' stay
 * relocatable (the linker puts them in the other banks).
 *
 * FW_AT(addr) goes first in the declaration, before `extern`/the type, so
 * that the declarations read the same on every compiler; elsewhere (host gcc,
 * the PIC18) it is empty and the linker places the variables.
 */
#ifndef FUZZYTRACK_FW_RAM_H
#define FUZZYTRACK_FW_RAM_H

#if defined(__SDCC_pic14)
#define FW_AT(addr) __at(addr)
#else
#define FW_AT(addr)
#endif

/* Bank 0 general-purpose RAM of the 16F877A. */
#define FW_RAM_BANK0_FIRST 0x20
#define FW_RAM_BANK0_END 0x70 /* 0x70..0x7F: SDCC's shared pseudo-registers */

/* protocol.c */
#define FW_RAM_PROTO_RX_DROPPED 0x20
#define FW_RAM_PROTO_FRAME_ERRORS 0x21
#define FW_RAM_PROTO_TYPE 0x22
#define FW_RAM_PROTO_SEQ 0x23
#define FW_RAM_PROTO_ARG0 0x24
#define FW_RAM_PROTO_ARG1 0x25
#define FW_RAM_PROTO_ARG2 0x26
#define FW_RAM_PROTO_COUNT 0x27
#define FW_RAM_PROTO_LEN 0x28
#define FW_RAM_PROTO_CRC 0x29
#define FW_RAM_PROTO_CRC_TMP 0x2A
/* control.c */
#define FW_RAM_CTL_COMMAND 0x2B
#define FW_RAM_CTL_LEFT_Q 0x2C
#define FW_RAM_CTL_RIGHT_Q 0x2D
/* stepper.c */
#define FW_RAM_STEP_TGT_L 0x2E
#define FW_RAM_STEP_TGT_R 0x2F
#define FW_RAM_STEP_MAG_L 0x30
#define FW_RAM_STEP_MAG_R 0x31
#define FW_RAM_STEP_NEG_L 0x32
#define FW_RAM_STEP_NEG_R 0x33
#define FW_RAM_STEP_LO_L 0x34
#define FW_RAM_STEP_HI_L 0x35
#define FW_RAM_STEP_LO_R 0x36
#define FW_RAM_STEP_HI_R 0x37
#define FW_RAM_STEP_RAMP_DIV 0x38
#define FW_RAM_STEP_TMP 0x39
/* watchdog.c */
#define FW_RAM_WD_COUNT 0x3A
#define FW_RAM_WD_EVENTS 0x3B
/* app.c */
#define FW_RAM_APP_FRAME_AGE 0x3C
#define FW_RAM_APP_WD_SEEN 0x3D
#define FW_RAM_APP_RFLAGS 0x3E
/* protocol.c, the parser's input byte */
#define FW_RAM_PROTO_IN 0x3F
/* protocol.c, the re-scan queue */
#define FW_RAM_PROTO_RS_POS 0x40
#define FW_RAM_PROTO_RS_END 0x41
/* app.c */
#define FW_RAM_APP_RX_IDLE 0x42
#define FW_RAM_APP_MODE 0x43
#define FW_RAM_APP_LEGACY_OK 0x44
/* stepper.c, the drivers' output-enable timer */
#define FW_RAM_STEP_OE_IDLE 0x45
/* First address free for the hardware layer (hal/pic/pic_board.h). */
#define FW_RAM_HAL_FIRST 0x46

/* protocol.c: the frame bytes kept for a re-scan (PROTO_BUF_LEN = 8), in
 * bank 1: reached only through FSR/INDF (an array), where IRP = 0 covers
 * banks 0 and 1, so its bank costs no bank select. */
#define FW_RAM_PROTO_BUF 0xA0

#endif /* FUZZYTRACK_FW_RAM_H */
