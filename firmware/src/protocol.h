/*
 * protocol.h - chip side of the serial protocol (firmware/PROTOCOL.md,
 * version 2): CRC-8, the byte-at-a-time frame parser with its error counters,
 * and the byte values of the legacy commands and frame fields.
 *
 * The parser updates the CRC as the bytes arrive and keeps the fields (type,
 * seq, three payload bytes); it also keeps the bytes of the frame being
 * received (proto_buf, at most 7), so that a rejected frame's bytes after its
 * sync are scanned again for a sync: a frame cut short by lost bytes does not
 * swallow the valid frame right behind it.
 */
#ifndef FUZZYTRACK_PROTOCOL_H
#define FUZZYTRACK_PROTOCOL_H

#include <stdint.h>

#include "fw_ram.h"

#define PROTO_SYNC 0xA5u
#define PROTO_REPLY_SYNC 0x5Au
#define PROTO_TYPE_MEASUREMENT 0x01u
#define PROTO_TYPE_RATES 0x02u
#define PROTO_TYPE_COMMAND 0x03u /* a legacy letter inside a CRC'd frame */
#define PROTO_TYPE_HELLO 0x04u   /* identify request; answered by an identify reply */
#define PROTO_MEASUREMENT_LEN 7u
#define PROTO_RATES_LEN 6u
#define PROTO_COMMAND_LEN 5u
#define PROTO_HELLO_LEN 5u
#define PROTO_REPLY_LEN 9u
#define PROTO_IDENTIFY_LEN 11u
#define PROTO_BUF_LEN 8u /* >= the longest frame, a power of two */

/* Protocol version named by the identify reply. Version 1 was the paper's
 * bytes plus measurement and rate frames; 2 adds command and hello frames,
 * the identify reply, framed-only mode, the legacy gap rule and the re-scan
 * of rejected frames. */
#define PROTO_VERSION 2u

/* Identify reply: byte 2 is 'I' (never a command letter or 0, so a host
 * tells it from a status reply), byte 3 the firmware id. */
#define PROTO_IDENTIFY_MARK 0x49u
#if defined(__SDCC_pic14)
#define PROTO_FIRMWARE_ID 0xF1u /* fuzzytrack firmware on the PIC16F877A */
#elif defined(__SDCC_pic16) || defined(__XC8)
#define PROTO_FIRMWARE_ID 0xF2u /* ... on the PIC18F4550 */
#else
#define PROTO_FIRMWARE_ID 0xF0u /* ... the host build (libfwhost, tests) */
#endif

/* The first 4 bytes of the sha256 of the fuzzy_tables.c the image was built
 * with (the Makefile and pic.mk pass it); the identify reply carries it so a
 * host can tell which tables the chip runs. */
#ifndef FW_TABLES_HASH
#error "protocol.h: FW_TABLES_HASH (first 4 bytes of sha256 of fuzzy_tables.c) must be defined by the build"
#endif

/* Hello frame mode byte and identify reply mode byte. */
#define PROTO_HELLO_FRAMED_ONLY 0x01u  /* hello: ignore legacy bytes from now until reset */
#define PROTO_MODE_FRAMED_ONLY 0x01u   /* identify: legacy bytes are ignored now */
#define PROTO_MODE_BUILT_FRAMED 0x02u  /* identify: built framed-only (FW_FRAMED_ONLY) */

/* A legacy byte is executed only when the line was idle for at least this
 * many ramp-tick boundaries before it (2 -> the byte came more than 2 ms,
 * two byte times at 9600 baud, after the previous one; at least 4 ms is
 * always enough), or when the byte before it was an executed legacy byte.
 * Bytes inside a frame follow each other at the line rate (1.04 ms), so the
 * payload of a frame whose sync was lost or which was rejected is never
 * executed as a command. */
#define PROTO_LEGACY_GAP_RAMP_TICKS 2u

/* CRC-8/SMBUS: polynomial x^8 + x^2 + x + 1 (0x07), init 0, no reflection, no
 * final XOR; check value crc("123456789") = 0xF4. */
#define PROTO_CRC_POLY 0x07u

/* Measurement frame flags (byte 3). */
#define PROTO_MFLAG_FOUND 0x01u
#define PROTO_MFLAG_FUZZY 0x02u

/* Status reply flags (byte 7). */
#define PROTO_RFLAG_WATCHDOG 0x01u
#define PROTO_RFLAG_FUZZY 0x02u
#define PROTO_RFLAG_FOUND 0x04u
#define PROTO_RFLAG_LEGACY 0x08u

/* The paper's command letters. */
#define PROTO_CMD_SEARCH 0x50u  /* 'P' */
#define PROTO_CMD_FORWARD 0x46u /* 'F' */
#define PROTO_CMD_STOP 0x53u    /* 'S' */
#define PROTO_CMD_BACK 0x42u    /* 'B' */
#define PROTO_CMD_LEFT 0x4Cu    /* 'L' */
#define PROTO_CMD_RIGHT 0x52u   /* 'R' */
#define PROTO_CMD_NONE 0x00u    /* reply: rates came from fis_eval or a rate frame */

/* What proto_rx_byte() saw. */
#define PROTO_EV_NONE 0u   /* nothing complete (byte stored, or dropped and counted) */
#define PROTO_EV_SYNC 1u   /* a frame started: the caller starts its 20 ms timer */
#define PROTO_EV_BYTE 2u   /* a byte outside a frame, not a sync (a legacy command or junk: the
                            * caller decides and counts junk with proto_rx_dropped++); in proto_seq */
#define PROTO_EV_FRAME 3u  /* a frame with a good CRC; fields in proto_type, proto_seq, proto_arg0..2 */
#define PROTO_EV_REJECT 4u /* a frame was rejected (unknown type or bad CRC); its bytes after the
                            * sync are queued for a re-scan (proto_next) */

/* Error counters of the status reply; both wrap at 256. */
FW_AT(FW_RAM_PROTO_RX_DROPPED) extern uint8_t proto_rx_dropped;
FW_AT(FW_RAM_PROTO_FRAME_ERRORS) extern uint8_t proto_frame_errors;

/* Fields of the last frame (valid after PROTO_EV_FRAME until the next sync's
 * type byte). Measurement: arg0 = flags, arg1 = x_offset_q, arg2 = box_size_q.
 * Rates: arg0 = left_rate_q, arg1 = right_rate_q. */
FW_AT(FW_RAM_PROTO_TYPE) extern uint8_t proto_type;
FW_AT(FW_RAM_PROTO_SEQ) extern uint8_t proto_seq;
FW_AT(FW_RAM_PROTO_ARG0) extern uint8_t proto_arg0;
FW_AT(FW_RAM_PROTO_ARG1) extern uint8_t proto_arg1;
FW_AT(FW_RAM_PROTO_ARG2) extern uint8_t proto_arg2;

/* The CRC-8 accumulator: the parser's while a frame comes in, then the
 * reply's (app.c sets it to 0 and feeds the reply bytes; a reply is built
 * only when no frame is being received). Main loop only. */
FW_AT(FW_RAM_PROTO_CRC) extern uint8_t proto_crc;

/* One CRC-8 step: proto_crc becomes the CRC of the bytes so far followed by
 * b. Byte-wise in closed form (protocol.c), no loop and no table: about 40
 * instructions on the pic14, where the 8 shift/xor rounds took 198 cycles
 * and a 256-byte table would take 256 program words (the 16F877A has 8,192 in
 * four pages, firmware/README.md "Resources"). */
void proto_crc_byte(uint8_t b);

/* Reset the parser and zero the counters. */
void proto_init(void);

/* The byte for proto_rx_byte() (a global rather than an argument: SDCC's
 * pic14 code keeps an argument in a temporary whose bank it must select at
 * every use). */
FW_AT(FW_RAM_PROTO_IN) extern uint8_t proto_in;

/* Feed the received byte in proto_in; returns a PROTO_EV_* code. */
uint8_t proto_rx_byte(void);

/* After PROTO_EV_REJECT (and as long as it returns 1): put the next byte of
 * the re-scan into proto_in, for the caller to feed with proto_rx_byte()
 * like a received byte, except that it is never a legacy command (it is not
 * preceded by an idle line). Returns 0 when nothing is left to re-scan. */
uint8_t proto_next(void);

/* Bytes kept for the re-scan: the frame being received (proto_buf[0] is its
 * sync) followed by any bytes still queued. Main loop only. */
FW_AT(FW_RAM_PROTO_BUF) extern uint8_t proto_buf[PROTO_BUF_LEN];

/* Bytes of the frame being received so far; 0 when none (after its sync
 * byte it is nonzero). Read-only outside protocol.c. */
FW_AT(FW_RAM_PROTO_COUNT) extern uint8_t proto_count;

/* Abandon the frame being received (timeout; call only while proto_count is
 * nonzero and no re-scan is pending): all its bytes are dropped (no re-scan:
 * they are at least 20 ms old), counted like a bad CRC. */
void proto_abandon(void);

#endif /* FUZZYTRACK_PROTOCOL_H */
