/*
 * protocol.c - CRC-8 and the frame parser (firmware/PROTOCOL.md).
 *
 * State: proto_count = bytes of the current frame received so far (0 = no
 * frame, waiting for a sync or legacy byte), kept in proto_buf[0..count-1];
 * proto_len = that frame's length once its type byte is known, proto_crc =
 * CRC over its bytes after the sync; proto_buf[proto_rs_pos..proto_rs_end-1]
 * = bytes of rejected frames still to be re-scanned.
 */
#include "protocol.h"

FW_AT(FW_RAM_PROTO_RX_DROPPED) uint8_t proto_rx_dropped;
FW_AT(FW_RAM_PROTO_FRAME_ERRORS) uint8_t proto_frame_errors;
FW_AT(FW_RAM_PROTO_TYPE) uint8_t proto_type;
FW_AT(FW_RAM_PROTO_SEQ) uint8_t proto_seq;
FW_AT(FW_RAM_PROTO_ARG0) uint8_t proto_arg0;
FW_AT(FW_RAM_PROTO_ARG1) uint8_t proto_arg1;
FW_AT(FW_RAM_PROTO_ARG2) uint8_t proto_arg2;
FW_AT(FW_RAM_PROTO_COUNT) uint8_t proto_count;
FW_AT(FW_RAM_PROTO_CRC) uint8_t proto_crc;
FW_AT(FW_RAM_PROTO_IN) uint8_t proto_in;
FW_AT(FW_RAM_PROTO_LEN) static uint8_t proto_len;
FW_AT(FW_RAM_PROTO_CRC_TMP) static uint8_t proto_crc_tmp; /* also proto_reject's write index */
FW_AT(FW_RAM_PROTO_RS_POS) static uint8_t proto_rs_pos;   /* next queued byte to re-scan */
FW_AT(FW_RAM_PROTO_RS_END) static uint8_t proto_rs_end;   /* end of the queue (pos == end: empty) */
FW_AT(FW_RAM_PROTO_BUF) uint8_t proto_buf[PROTO_BUF_LEN];

/*
 * CRC-8, polynomial P = x^8 + x^2 + x + 1, MSB first. One byte step is
 * linear over GF(2): with t = crc ^ b (as a polynomial of degree <= 7),
 *     crc' = t * x^8 mod P = t * (x^2 + x + 1) mod P,
 * and t * (x^2 + x + 1) = t ^ t<<1 ^ t<<2 has degree <= 9. Its bits 8 and 9
 * are h = t>>6 ^ t>>7 (bit 9 comes from t7 via t<<2; bit 8 from t6 via t<<2
 * and t7 via t<<1), and reducing h * x^8 again gives h * (x^2 + x + 1), of
 * degree <= 3, so with v = (t ^ h) (h <= 3: no overlap with the shifts out)
 *     crc' = v ^ v<<1 ^ v<<2   (all 8-bit).
 * tests/test_fw.c compares it with the bitwise and the table CRC.
 */
void proto_crc_byte(uint8_t b)
{
    proto_crc ^= b;
    proto_crc_tmp = (uint8_t)(proto_crc >> 6);
    proto_crc_tmp ^= (uint8_t)(proto_crc_tmp >> 1); /* h */
    proto_crc ^= proto_crc_tmp;                     /* v */
    proto_crc_tmp = (uint8_t)(proto_crc << 1);
    proto_crc_tmp ^= (uint8_t)(proto_crc_tmp << 1); /* v<<1 ^ v<<2 */
    proto_crc ^= proto_crc_tmp;
}

void proto_init(void)
{
    proto_rx_dropped = 0u;
    proto_frame_errors = 0u;
    proto_count = 0u;
    proto_rs_pos = 0u;
    proto_rs_end = 0u;
    /* The other fields are written before they are read. */
}

/* Drop the current frame whole (timeout): its bytes so far count as dropped,
 * the frame as one error; then wait for the next sync. */
void proto_abandon(void)
{
    proto_rx_dropped += proto_count;
    proto_frame_errors++;
    proto_count = 0u;
}

/*
 * Reject the frame in proto_buf[0..proto_count-1] (unknown type or bad CRC):
 * one frame error, its sync byte dropped, and its other bytes queued for a
 * re-scan in front of whatever was still queued. During a re-scan the
 * candidate frame's bytes were copied from queue positions before
 * proto_rs_pos, so proto_count <= proto_rs_pos and moving the unread rest
 * down to proto_buf[proto_count] never overwrites an unread byte. Every
 * rejection drops one byte, so re-scans end.
 */
static void proto_reject(void)
{
    proto_frame_errors++;
    proto_rx_dropped++;
    proto_crc_tmp = proto_count;
    while (proto_rs_pos != proto_rs_end) {
        proto_buf[proto_crc_tmp] = proto_buf[proto_rs_pos];
        proto_crc_tmp++;
        proto_rs_pos++;
    }
    proto_rs_end = proto_crc_tmp;
    proto_rs_pos = 1u;
    proto_count = 0u;
}

uint8_t proto_next(void)
{
    if (proto_rs_pos == proto_rs_end) {
        proto_rs_pos = 0u;
        proto_rs_end = 0u;
        return 0u;
    }
    proto_in = proto_buf[proto_rs_pos];
    proto_rs_pos++;
    return 1u;
}

uint8_t proto_rx_byte(void)
{
    if (proto_count == 0u) {
        if (proto_in == PROTO_SYNC) {
            proto_buf[0] = PROTO_SYNC;
            proto_count = 1u;
            proto_crc = 0u;
            return PROTO_EV_SYNC;
        }
        /* Legacy command or junk: the caller decides (ctl_letter, the gap
         * rule, framed-only mode) and counts junk in proto_rx_dropped. */
        proto_seq = proto_in;
        return PROTO_EV_BYTE;
    }

    proto_buf[proto_count] = proto_in;
    proto_count++;
    if (proto_count == 2u) {
        proto_type = proto_in;
        if (proto_in == PROTO_TYPE_MEASUREMENT) {
            proto_len = PROTO_MEASUREMENT_LEN;
        } else if (proto_in == PROTO_TYPE_RATES) {
            proto_len = PROTO_RATES_LEN;
        } else if (proto_in == PROTO_TYPE_COMMAND || proto_in == PROTO_TYPE_HELLO) {
            proto_len = PROTO_COMMAND_LEN; /* == PROTO_HELLO_LEN */
        } else {
            proto_reject();
            return PROTO_EV_REJECT;
        }
    } else if (proto_count == proto_len) {
        /* The CRC byte. */
        if (proto_in != proto_crc) {
            proto_reject();
            return PROTO_EV_REJECT;
        }
        proto_count = 0u;
        return PROTO_EV_FRAME;
    } else if (proto_count == 3u) {
        proto_seq = proto_in;
    } else if (proto_count == 4u) {
        proto_arg0 = proto_in;
    } else if (proto_count == 5u) {
        proto_arg1 = proto_in;
    } else {
        proto_arg2 = proto_in;
    }
    proto_crc_byte(proto_in);
    return PROTO_EV_NONE;
}
