/*
 * hal_pic.c - hal.h on the PIC16F877A / PIC18F4550 board (pin map in
 * pic_board.h): STEP/DIR outputs to two UCN5804B drivers, two LEDs, UART
 * 9600 8N1 with interrupt-driven RX and TX rings, Timer2 tick interrupt that
 * runs app_tick()'s body (APP_TICK(), expanded in place: no call).
 */
#include "pic_board.h"

#include "app.h"
#include "hal.h"
#include "stepper.h"  /* APP_TICK() expands STEPPER_TICK() ... */
#include "watchdog.h" /* ... and WATCHDOG_RAMP_TICK() */

#include "pic_tick.h" /* needs APP_TICK_HZ from app.h */

#include "fuzzy_tables.h" /* FIS_RAM_BYTES */

/* pic.mk puts the generated interpolation's state right after the HAL's in
 * bank 0 (FIS_RAM_AT, FW_RAM_FIS_FIRST) on the 16F877A. */
#if defined(FW_RAM_FIS_FIRST)
typedef char pic_check_fis_ram[(FW_RAM_FIS_FIRST == PIC_RAM_END)
                               && (FW_RAM_FIS_FIRST + FIS_RAM_BYTES <= FW_RAM_BANK0_END) ? 1 : -1];
#endif

/* ---- UART rings ----------------------------------------------------------
 * Single producer / single consumer with uint8_t indices, so every index
 * update is one byte write and needs no interrupt lock (each index is
 * computed in W or a scratch byte and stored once, never "x++; x &= mask",
 * which would let the other side read an out-of-range index in between); one slot stays empty
 * to tell full from empty. Sizes are powers of two (index & mask) and small
 * because they sit in bank 0 of the 16F877A (80 bytes for every fixed-address
 * global, src/fw_ram.h):
 *  - RX 8: 7 bytes = 7.3 ms of line time at 9600 baud before a byte is lost,
 *    several times the longest main-loop pass (one fuzzy frame update,
 *    2,535 cycles = 0.5 ms measured on the 16F877A, plus hal_uart_tx()
 *    waiting for at most a byte time or two).
 *  - TX 8: 7 queued bytes + TXREG + the transmit shift register hold a
 *    whole 9-byte status reply (the ISR moves the first two on at once), so
 *    a reply queued into an idle UART never waits; hal_uart_tx() waits only
 *    when replies follow each other faster than the line drains them. */
#define PIC_RX_SIZE 8u
#define PIC_TX_SIZE 8u
#define PIC_RX_MASK (PIC_RX_SIZE - 1u)
#define PIC_TX_MASK (PIC_TX_SIZE - 1u)

#if (PIC_RX_SIZE != PIC_RAM_TX_BUF - PIC_RAM_RX_BUF) || (PIC_TX_SIZE != PIC_RAM_END - PIC_RAM_TX_BUF)
#error "hal_pic.c: the ring sizes do not match the RAM map in pic_board.h"
#endif

FW_AT(PIC_RAM_ISR_NEXT) static uint8_t pic_isr_next; /* ISR scratch */
FW_AT(PIC_RAM_RX_BUF) static volatile uint8_t rx_buf[PIC_RX_SIZE];
FW_AT(PIC_RAM_RX_HEAD) volatile uint8_t pic_rx_head; /* written by the ISR */
FW_AT(PIC_RAM_RX_TAIL) volatile uint8_t pic_rx_tail; /* written by the main loop */
FW_AT(PIC_RAM_TX_BUF) static volatile uint8_t tx_buf[PIC_TX_SIZE];
FW_AT(PIC_RAM_TX_HEAD) static volatile uint8_t tx_head; /* written by the main loop */
FW_AT(PIC_RAM_TX_TAIL) static volatile uint8_t tx_tail; /* written by the ISR */

FW_AT(PIC_RAM_RX_LOST) uint8_t pic_rx_lost;
#if defined(PIC_FAMILY_PIC14)
FW_AT(PIC_RAM_PORTB_SHADOW) uint8_t pic_portb_shadow;
#endif

/* Ring slot access. On the pic14 the rings sit at fixed bank-0 addresses, so
 * a slot is reached through FSR/INDF with a one-byte address (IRP = 0 selects
 * banks 0/1): SDCC would otherwise build a 16-bit address through
 * temporaries for every access. The interrupt saves and restores FSR and
 * STATUS (SDCC's prologue), so main-line and interrupt uses do not clash. */
#if defined(__SDCC_pic14)
#define PIC_SLOT(base, index) \
    do { \
        STATUSbits.IRP = 0; \
        FSR = (uint8_t)(index); \
        FSR += (uint8_t)(base); \
    } while (0)
#define PIC_RX_SLOT(index) PIC_SLOT(PIC_RAM_RX_BUF, (index))
#define PIC_TX_SLOT(index) PIC_SLOT(PIC_RAM_TX_BUF, (index))
#define PIC_SLOT_VALUE INDF
#endif

/* Interrupt context on the pic14: SDCC's interrupt prologue saves W, STATUS,
 * PCLATH and FSR, but not the STK00..STK12 pseudo-registers through which
 * functions receive their second and further argument bytes. So no code
 * reachable from the interrupt may use them, or an interrupt landing while
 * the main line passes arguments (e.g. to fis_eval) would corrupt them. With
 * the pin macros of pic_pins.h, the tick's code (APP_TICK()) calls nothing; the gpsim tests
 * (tests/firmware/test_pic_gpsim.py) check in the generated assembly that no
 * STKnn is touched on the interrupt path, that no function with static
 * scratch is shared by both contexts, and the 8-level hardware stack. */

/* ---- hal.h ---------------------------------------------------------------- */

void hal_uart_tx(uint8_t b)
{
#if defined(FUZZYTRACK_BENCH)
    /* Bench (interrupts off, nothing drains the ring): drop the oldest byte
     * instead of waiting, so a 9-byte reply costs what it costs when the
     * ISR drains the ring, without the wait. */
    if ((uint8_t)((tx_head + 1u) & PIC_TX_MASK) == tx_tail) {
        tx_tail = (uint8_t)((tx_tail + 1u) & PIC_TX_MASK);
    }
#else
    /* Ring full: wait, the TX interrupt frees one slot per 1.04 ms byte. */
    while ((uint8_t)((tx_head + 1u) & PIC_TX_MASK) == tx_tail) {
    }
#endif
#if defined(PIC_SLOT_VALUE)
    PIC_TX_SLOT(tx_head);
    PIC_SLOT_VALUE = b;
#else
    tx_buf[tx_head] = b;
#endif
    tx_head = (uint8_t)((tx_head + 1u) & PIC_TX_MASK);
    PIE1bits.TXIE = 1; /* TXIF is set while TXREG is empty: the ISR sends */
}

/* STEP pulse width: the UCN5804B data sheet (Allegro) asks for >= 3.0 us
 * STEP INPUT pulses; the stepper holds each level for a tick, so a tick
 * must last >= 15 instruction cycles (3 us at 5 MHz). */
#if (PIC_TICK_CYCLES < 15UL)
#error "hal_pic.c: a tick period shorter than 3 us (15 cycles) violates the UCN5804B STEP pulse width"
#endif

/* Function versions, for builds without -DHAL_TARGET_PINS="pic_pins.h"
 * (pic.mk passes it, and pic_pins.h then makes both macros). */
#ifndef hal_step
void hal_step(uint8_t motor, uint8_t level)
{
    if (motor == 0u) {
        if (level != 0u) {
            PIC_STEP_L = 1;
        } else {
            PIC_STEP_L = 0;
        }
    } else {
        if (level != 0u) {
            PIC_STEP_R = 1;
        } else {
            PIC_STEP_R = 0;
        }
    }
}
#endif

#ifndef hal_dir
void hal_dir(uint8_t motor, uint8_t level)
{
    if (motor == 0u) {
        if (level != 0u) {
            PIC_DIR_L = 1;
        } else {
            PIC_DIR_L = 0;
        }
    } else {
        if (level != 0u) {
            PIC_DIR_R = 1;
        } else {
            PIC_DIR_R = 0;
        }
    }
}
#endif

#ifndef hal_enable
void hal_enable(uint8_t on)
{
    if (on != 0u) {
        PIC_OE_N = 0;
    } else {
        PIC_OE_N = 1;
    }
}
#endif

#ifndef hal_led
void hal_led(uint8_t led, uint8_t on)
{
    if (led == 0u) {
        if (on != 0u) {
            PIC_LED0 = 1;
        } else {
            PIC_LED0 = 0;
        }
    } else {
        if (on != 0u) {
            PIC_LED1 = 1;
        } else {
            PIC_LED1 = 0;
        }
    }
}
#endif

/* ---- start-up ------------------------------------------------------------ */

#if defined(__SDCC_pic14)
/* Replaces libsdcc's pic14 start-up (idata.c: a generic loop over the
 * linker's .cinit records that copies initialised data to RAM, 156 words and
 * 13 bytes of RAM) with a jump to main: the firmware has no initialised
 * data (every variable is set by the init functions), and pic.mk fails the
 * build when the map shows any idata section, which this start-up would
 * leave uninitialised. The reset vector (SDCC's crt) jumps here. */
void _sdcc_gsinit_startup(void) __naked
{
    __asm
        EXTERN _main
        PAGESEL _main
        GOTO _main
    __endasm;
}
#endif

/* ---- board bring-up ------------------------------------------------------- */

void pic_board_init(void)
{
    PIC_GIE = 0;

    /* All analog inputs off: PORTA/PORTE (and PORTB<4:0> on the 18F4550,
     * whose PBADEN config bit is also off) read as digital. */
#if defined(PIC_FAMILY_PIC16)
    ADCON1 = 0x0F;
    CMCON = 0x07;
#else
    ADCON1 = 0x06;
    CMCON = 0x07;
#endif

    /* Drivers released (OE high, as the board's pull-up held it through
     * reset); the stepper enables them when a motor starts (stepper.h). */
    PIC_OUT_D = (uint8_t)(1u << PIC_OE_N_BIT);
    TRISD = (uint8_t)~((1u << PIC_LED0_BIT) | (1u << PIC_LED1_BIT) | (1u << PIC_OE_N_BIT));
    /* STEP low, DIR low, HALF-STEP low + ONE-PHASE low = two-phase drive. */
#if defined(PIC_FAMILY_PIC14)
    pic_portb_shadow = 0x00;
    PORTB = pic_portb_shadow;
#else
    PIC_OUT_B = 0x00;
#endif
    TRISB = (uint8_t)~((1u << PIC_STEP_L_BIT) | (1u << PIC_DIR_L_BIT) | (1u << PIC_STEP_R_BIT)
                       | (1u << PIC_DIR_R_BIT) | (1u << PIC_HALF_STEP_BIT)
                       | (1u << PIC_ONE_PHASE_BIT));

    /* UART: RC6 must be an output for TX to drive the pin (TRISC6 = 0),
     * RC7 an input. */
    TRISCbits.TRISC6 = 0;
    TRISCbits.TRISC7 = 1;
    SPBRG = PIC_UART_SPBRG;
    TXSTA = 0x24; /* TXEN | BRGH, 8-bit, async */
    RCSTA = 0x90; /* SPEN | CREN, 8-bit */
    pic_rx_head = 0u;
    pic_rx_tail = 0u;
    tx_head = 0u;
    tx_tail = 0u;

    /* Timer2 at APP_TICK_HZ (pic_tick.h). */
    TMR2 = 0;
    PR2 = (uint8_t)PIC_T2_PR2;
    T2CON = PIC_T2CON_VALUE;
    PIR1bits.TMR2IF = 0;
}

void pic_board_start(void)
{
    /* Bytes that arrived while interrupts were off overran the 2-byte FIFO:
     * clear the overrun (CREN 0 -> 1) and drop whatever is left. */
    if (RCSTAbits.OERR) {
        RCSTAbits.CREN = 0;
        RCSTAbits.CREN = 1;
    }
    while (PIR1bits.RCIF) {
        pic_rx_lost = RCREG; /* read to drop; the counter is reset below */
    }
    pic_rx_lost = 0u;
    PIR1bits.TMR2IF = 0;
    PIE1bits.RCIE = 1;
    PIE1bits.TMR2IE = 1;
    PIC_PEIE = 1;
    PIC_GIE = 1;
}

uint8_t pic_rx_get(void)
{
    uint8_t b;
#if defined(PIC_SLOT_VALUE)
    PIC_RX_SLOT(pic_rx_tail);
    b = PIC_SLOT_VALUE;
#else
    b = rx_buf[pic_rx_tail];
#endif
    pic_rx_tail = (uint8_t)((pic_rx_tail + 1u) & PIC_RX_MASK);
    return b;
}

#if defined(FUZZYTRACK_BENCH)
/* Bench only (interrupts off, nothing drains the TX ring): drop queued bytes. */
void pic_tx_discard(void)
{
    tx_tail = tx_head;
    PIE1bits.TXIE = 0;
}
#endif

/* Wait n Timer2 periods by polling TMR2IF; only valid while interrupts are
 * off (the ISR would clear the flag first). */
static void pic_wait_ticks(uint8_t n)
{
    do {
        while (!PIR1bits.TMR2IF) {
        }
        PIR1bits.TMR2IF = 0;
    } while (--n != 0u);
}

/* 50 ms in ticks: 250 at 5 kHz. */
#define PIC_TICKS_50MS ((APP_TICK_HZ) / 20u)
#if (((APP_TICK_HZ) / 20u) < 1u) || (((APP_TICK_HZ) / 20u) > 255u)
#error "hal_pic.c: the LED blink timing needs 20 <= APP_TICK_HZ <= 5100"
#endif

#ifndef PIC_BLINK_COUNT
#define PIC_BLINK_COUNT 2u /* blinks */
#endif
#ifndef PIC_BLINK_SLICES
#define PIC_BLINK_SLICES 3u /* 50 ms slices per on or off phase: 150 ms */
#endif

/* Paper, Fig. 9: "Two red LEDs will blink to indicate that the
 * initialization has been completed." Both LEDs on 150 ms / off 150 ms,
 * PIC_BLINK_COUNT times (0.6 s), before the interrupts are enabled. */
void pic_blink_leds(void)
{
    uint8_t i;
    uint8_t j;
    /* Both LEDs start off (pic_board_init), so each toggle alternates on/off. */
    for (i = 0u; i < (uint8_t)(2u * PIC_BLINK_COUNT); i++) {
        PIC_OUT_D ^= (uint8_t)((1u << PIC_LED0_BIT) | (1u << PIC_LED1_BIT));
        for (j = 0u; j < PIC_BLINK_SLICES; j++) {
            pic_wait_ticks((uint8_t)PIC_TICKS_50MS);
        }
    }
}

/* ---- interrupt ------------------------------------------------------------ */

#if defined(__SDCC_pic14)
#define PIC_ISR_VECTOR 0 /* pic14: the one interrupt vector, 0x0004 */
#else
#define PIC_ISR_VECTOR 1 /* pic16: high-priority vector 0x0008 (IPEN = 0) */
#endif

#if defined(__SDCC)
void pic_isr(void) __interrupt(PIC_ISR_VECTOR)
#else
void __interrupt() pic_isr(void)
#endif
{
    /* RX first: the hardware FIFO holds only 2 bytes. The slot at the head
     * is always free (one stays empty), so store first, then advance unless
     * that would make the ring look empty (= full: the byte is lost). */
    while (PIR1bits.RCIF) {
        if (RCSTAbits.OERR) {
            RCSTAbits.CREN = 0;
            RCSTAbits.CREN = 1;
            pic_rx_lost++;
        }
        /* A framing error (FERR) still delivers the byte: the protocol
         * parser counts it as corrupt. */
#if defined(PIC_SLOT_VALUE)
        PIC_RX_SLOT(pic_rx_head);
        PIC_SLOT_VALUE = RCREG;
#else
        rx_buf[pic_rx_head] = RCREG;
#endif
        pic_isr_next = pic_rx_head;
        pic_isr_next++;
        pic_isr_next &= PIC_RX_MASK;
        if (pic_isr_next == pic_rx_tail) {
            pic_rx_lost++;
        } else {
            pic_rx_head = pic_isr_next;
        }
    }

    if (PIR1bits.TMR2IF) {
        PIR1bits.TMR2IF = 0;
        APP_TICK(); /* app_tick()'s body, in place (app.h) */
    }

    if (PIE1bits.TXIE && PIR1bits.TXIF) {
        if (tx_tail == tx_head) {
            PIE1bits.TXIE = 0;
        } else {
#if defined(PIC_SLOT_VALUE)
            PIC_TX_SLOT(tx_tail);
            TXREG = PIC_SLOT_VALUE;
#else
            TXREG = tx_buf[tx_tail];
#endif
            tx_tail = (uint8_t)((tx_tail + 1u) & PIC_TX_MASK);
        }
    }
}
