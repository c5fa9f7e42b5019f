/*
 * app.c - glue: bytes -> parser -> controller -> stepper targets -> reply;
 * the timer tick: step generation, frame timer, watchdog time base; LEDs.
 *
 * LEDs after start-up (the power-on blink is the PIC main's, hal/pic/):
 *   LED 0 stays off; LED 1 is lit while the link watchdog holds the motors
 *   stopped (from the timeout until the next valid byte or frame).
 */
#include "app.h"

#include "control.h"
#include "hal.h"
#include "protocol.h"
#include "stepper.h"
#include "watchdog.h"

FW_AT(FW_RAM_APP_FRAME_AGE) volatile uint8_t app_frame_age;
FW_AT(FW_RAM_APP_RX_IDLE) volatile uint8_t app_rx_idle;

FW_AT(FW_RAM_APP_WD_SEEN) static uint8_t app_wd_seen;     /* wd_events when the last reply saw it */
FW_AT(FW_RAM_APP_RFLAGS) static uint8_t app_rflags;       /* flags of the reply being built */
FW_AT(FW_RAM_APP_MODE) static uint8_t app_mode;           /* PROTO_MODE_* bits */
FW_AT(FW_RAM_APP_LEGACY_OK) static uint8_t app_legacy_ok; /* the byte being fed may be a legacy command */

#ifndef FW_FRAMED_ONLY
#define FW_FRAMED_ONLY 0
#endif
#if FW_FRAMED_ONLY
#define APP_MODE_AT_RESET (PROTO_MODE_FRAMED_ONLY | PROTO_MODE_BUILT_FRAMED)
#else
#define APP_MODE_AT_RESET 0u
#endif

void app_init(void)
{
    proto_init();
    stepper_init();
    WATCHDOG_INIT();
    app_frame_age = 0xFFu;
    app_rx_idle = 0xFFu;
    app_wd_seen = 0u;
    app_mode = APP_MODE_AT_RESET;
    app_legacy_ok = 0u;
    hal_led(0u, 0u);
    hal_led(1u, 0u);
}

void app_tick(void)
{
    APP_TICK();
}

/* One reply byte: into the reply's CRC (proto_crc) and out. */
static void app_send(uint8_t b)
{
    proto_crc_byte(b);
    hal_uart_tx(b);
}

/* A frame not completed FRAME_TIMEOUT_RAMP_TICKS ramp ticks after its sync
 * (20..22 ms) is abandoned, counted like a bad CRC. */
#define APP_CHECK_TIMEOUT() \
    do { \
        if (proto_count != 0u && app_frame_age >= FRAME_TIMEOUT_RAMP_TICKS) { \
            proto_abandon(); \
        } \
    } while (0)

/* The identify reply to a hello frame (PROTOCOL.md): firmware id, protocol
 * version, mode, the tables' hash. */
#define APP_TABLES_HASH_BYTE(shift) ((uint8_t)(((unsigned long)(FW_TABLES_HASH) >> (shift)) & 0xFFUL))

/*
 * The controller runs and the reply goes out as soon as the byte completing
 * a legacy command or frame is fed, here, not in a separate function: on the
 * PIC16F877A the deepest call chain is then
 *   main -> app_rx_byte -> ctl_measurement -> fis_eval_q -> (its table
 *   read, 1 level in the generated code) = 4, + the interrupt (which
 *   expands app_tick's body, APP_TICK()) = 1: 5 levels,
 * within the 8-level hardware stack (firmware/README.md, "Stack budget"; the
 * build measures it, `fuzzytrack firmware build` stack_levels).
 *
 * One received byte may complete several messages: a rejected frame's bytes
 * are re-scanned (proto_next) in the same call, and a frame found among them
 * is answered like any other.
 */
void app_rx_byte(uint8_t b)
{
    uint8_t ev;

    /* The gap rule (protocol.h, PROTO_LEGACY_GAP_RAMP_TICKS): a legacy byte
     * counts only after an idle line or right after an executed one. */
    if (app_rx_idle >= PROTO_LEGACY_GAP_RAMP_TICKS) {
        app_legacy_ok = 1u;
    }
    app_rx_idle = 0u;
    proto_in = b;
    APP_CHECK_TIMEOUT();
    do {
        ev = proto_rx_byte();
        if (ev == PROTO_EV_SYNC) {
            app_frame_age = 0u;
            app_legacy_ok = 0u;
            continue;
        }
        if (ev == PROTO_EV_BYTE) {
            ctl_command = proto_seq;
            if (app_legacy_ok == 0u || app_mode != 0u || ctl_letter() == 0u) {
                /* Junk, a legacy byte in framed-only mode, a letter without
                 * the gap, or a re-scanned byte: dropped (no watchdog kick). */
                proto_rx_dropped++;
                app_legacy_ok = 0u;
                continue;
            }
            app_rflags = PROTO_RFLAG_LEGACY;
        } else if (ev == PROTO_EV_FRAME) {
            app_legacy_ok = 0u;
            if (proto_type == PROTO_TYPE_MEASUREMENT) {
                app_rflags = ctl_measurement();
            } else if (proto_type == PROTO_TYPE_RATES) {
                ctl_rates();
                app_rflags = 0u;
            } else if (proto_type == PROTO_TYPE_COMMAND) {
                ctl_command = proto_arg0;
                if (ctl_letter() == 0u) {
                    /* A good CRC around a byte that is no command: rejected
                     * whole (a sender's bug, not line noise: no re-scan). */
                    proto_rx_dropped += PROTO_COMMAND_LEN;
                    proto_frame_errors++;
                    continue;
                }
                app_rflags = 0u;
            } else {
                /* Hello: a valid frame (re-arms the watchdog), no new
                 * targets; reserved mode bits are ignored. */
                if ((proto_arg0 & PROTO_HELLO_FRAMED_ONLY) != 0u) {
                    app_mode |= PROTO_MODE_FRAMED_ONLY;
                }
                WATCHDOG_KICK();
                hal_uart_tx(PROTO_REPLY_SYNC);
                proto_crc = 0u;
                app_send(proto_seq);
                app_send(PROTO_IDENTIFY_MARK);
                app_send(PROTO_FIRMWARE_ID);
                app_send(PROTO_VERSION);
                app_send(app_mode);
                app_send(APP_TABLES_HASH_BYTE(24));
                app_send(APP_TABLES_HASH_BYTE(16));
                app_send(APP_TABLES_HASH_BYTE(8));
                app_send(APP_TABLES_HASH_BYTE(0));
                hal_uart_tx(proto_crc);
                continue;
            }
        } else {
            /* PROTO_EV_NONE (a byte inside a frame) or PROTO_EV_REJECT (its
             * bytes are queued: the loop re-scans them, never as legacy
             * bytes, whatever idle time came before this byte). */
            app_legacy_ok = 0u;
            continue;
        }
        /* Kick before the new targets are written: a timeout landing between
         * the two would otherwise zero the fresh targets. wd_count and the
         * targets are volatile, so the compiler keeps the stores in this
         * order; each is one byte, so the interrupt never sees half a store. */
        WATCHDOG_KICK();
        stepper_set_targets(ctl_left_q, ctl_right_q);

        if (wd_events != app_wd_seen) {
            app_wd_seen = wd_events;
            app_rflags |= PROTO_RFLAG_WATCHDOG;
        }
        hal_led(1u, 0u);

        /* No frame is being received now (the byte just completed one, or
         * was a legacy byte outside frames), so the parser's CRC accumulator is
         * free for the reply's. */
        hal_uart_tx(PROTO_REPLY_SYNC);
        proto_crc = 0u;
        app_send(proto_seq);
        app_send(ctl_command);
        app_send((uint8_t)ctl_left_q);
        app_send((uint8_t)ctl_right_q);
        app_send(proto_rx_dropped);
        app_send(proto_frame_errors);
        app_send(app_rflags);
        hal_uart_tx(proto_crc);
    } while (proto_next() != 0u);
}

void app_poll(void)
{
    APP_CHECK_TIMEOUT();
    if (wd_events != app_wd_seen) {
        /* The watchdog stopped the motors: LED 1 on until the next valid
         * input, whose reply reports it. */
        hal_led(1u, 1u);
    }
}
