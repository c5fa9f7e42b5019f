/*
 * pic_board.h - board description of the fuzzytrack PIC controller.
 *
 * One 40-pin board, two pin-compatible parts: PIC16F877A (SDCC pic14) and
 * PIC18F4550 (SDCC pic16), both clocked by a 20 MHz crystal in HS mode, so
 * one instruction cycle is Fosc/4 = 200 ns on both.
 *
 * Pin map (same on both parts):
 *
 *   pin   PIC      signal                       UCN5804B pin (driver #1 = left, #2 = right)
 *   ----  -------  ---------------------------  -------------------------------------------
 *   33    RB0      STEP  left motor             #1 pin 11 STEP INPUT (rising edge steps)
 *   34    RB1      DIR   left motor             #1 pin 14 DIRECTION
 *   35    RB2      STEP  right motor            #2 pin 11 STEP INPUT
 *   36    RB3      DIR   right motor            #2 pin 14 DIRECTION (RB3 is PGM on the
 *                                               16F877A: LVP is off so it is plain I/O)
 *   37    RB4      HALF-STEP, both drivers      #1/#2 pin 10, held low
 *   38    RB5      ONE-PHASE, both drivers      #1/#2 pin 9, held low (PGM on the 18F4550,
 *                                               LVP off) -> with pin 10 low: two-phase
 *                                               full-step drive, the most torque
 *   39/40 RB6/RB7  (ICSP PGC/PGD, left free)
 *   19    RD0      LED 0 (red), active high
 *   20    RD1      LED 1 (red), active high
 *   21    RD2      OUTPUT ENABLE, both drivers  #1/#2 pin 15, active low: released (high)
 *                                               from reset until a motor starts, and again
 *                                               when both stand still (config.h OE_IDLE_*)
 *                                               or the link watchdog stopped them
 *   25    RC6      UART TX -> host RX           9600 8N1
 *   26    RC7      UART RX <- host TX
 *   13/14 OSC1/2   20 MHz crystal, HS mode
 *
 * External pull-up on RD2 (required): while the chip is in reset (power-up,
 * MCLR, brown-out) and until pic_board_init() runs, every port pin is an
 * input and OUTPUT ENABLE would float, so the drivers could energise the coils
 * and take noise on STEP for steps. A 10 kohm resistor from RD2 / pin 15 of
 * both UCN5804Bs to +5 V holds the outputs released then; the firmware drives
 * RD2 high (released) first thing and low only when a motor starts.
 *
 * Compiler glue: SDCC (pic14/pic16) is the compiler used here; the XC8
 * spellings are given where they differ so that the HAL ports by editing only
 * this header.
 */
#ifndef FUZZYTRACK_PIC_BOARD_H
#define FUZZYTRACK_PIC_BOARD_H

#include <stdint.h>

#include "fw_ram.h"

#if defined(__SDCC_pic14)
/* The bit-name macros of SDCC's pic14 headers (e.g. "#define RCIF
 * PIR1bits.RCIF") would clash with the field names of the bit structs. */
#define NO_BIT_DEFINES
#include <pic16regs.h>
#define PIC_FAMILY_PIC14 1
#elif defined(__SDCC_pic16)
#include <pic18fregs.h>
#define PIC_FAMILY_PIC16 1
#elif defined(__XC8)
#include <xc.h>
#if defined(_PIC18)
#define PIC_FAMILY_PIC16 1
#else
#define PIC_FAMILY_PIC14 1
#endif
#else
#error "pic_board.h: build with SDCC -mpic14/-mpic16 (or XC8) for a PIC target"
#endif

/* Crystal and instruction clock. */
#define PIC_FOSC_HZ 20000000UL
#define PIC_FCY_HZ (PIC_FOSC_HZ / 4UL) /* 5 MHz: 200 ns per instruction cycle */

/* UART 9600 8N1 with BRGH=1: baud = Fosc / (16 (SPBRG + 1)) = 20e6 / 2080
 * = 9615.4 baud, +0.16 % from 9600 (well inside the ~2 % an 8N1 receiver
 * tolerates). Same SPBRG on both parts with BRG16=0. */
#define PIC_UART_SPBRG 129u

/* Output bits. On the PIC18 outputs go through LATx (no read-modify-write
 * hazard); the PIC16F877A has no LAT registers, so PORTx is written. */
#define PIC_STEP_L_BIT 0u
#define PIC_DIR_L_BIT 1u
#define PIC_STEP_R_BIT 2u
#define PIC_DIR_R_BIT 3u
#define PIC_HALF_STEP_BIT 4u
#define PIC_ONE_PHASE_BIT 5u
#define PIC_LED0_BIT 0u
#define PIC_LED1_BIT 1u
#define PIC_OE_N_BIT 2u

#if defined(PIC_FAMILY_PIC16)
#define PIC_OUT_B LATB
#define PIC_OUT_D LATD
#define PIC_OUT_B_BITS LATBbits
#define PIC_OUT_D_BITS LATDbits
#define PIC_STEP_L PIC_OUT_B_BITS.LATB0
#define PIC_DIR_L PIC_OUT_B_BITS.LATB1
#define PIC_STEP_R PIC_OUT_B_BITS.LATB2
#define PIC_DIR_R PIC_OUT_B_BITS.LATB3
#define PIC_LED0 PIC_OUT_D_BITS.LATD0
#define PIC_LED1 PIC_OUT_D_BITS.LATD1
#define PIC_OE_N PIC_OUT_D_BITS.LATD2
#else
#define PIC_OUT_B PORTB
#define PIC_OUT_D PORTD
#define PIC_OUT_B_BITS PORTBbits
#define PIC_OUT_D_BITS PORTDbits
#define PIC_STEP_L PIC_OUT_B_BITS.RB0
#define PIC_DIR_L PIC_OUT_B_BITS.RB1
#define PIC_STEP_R PIC_OUT_B_BITS.RB2
#define PIC_DIR_R PIC_OUT_B_BITS.RB3
#define PIC_LED0 PIC_OUT_D_BITS.RD0
#define PIC_LED1 PIC_OUT_D_BITS.RD1
#define PIC_OE_N PIC_OUT_D_BITS.RD2
#endif

/* Interrupt enable bit: GIE on both families (GIEH on the PIC18 with IPEN=0). */
#define PIC_GIE INTCONbits.GIE
#define PIC_PEIE INTCONbits.PEIE

/* Board bring-up and the UART rings live in hal_pic.c. */
void pic_board_init(void);  /* ports, UART, tick timer; interrupts still off */
void pic_blink_leds(void);  /* power-on LED pattern, 0.6 s; interrupts still off */
void pic_board_start(void); /* enable interrupts: ticks and RX start */
uint8_t pic_rx_get(void);   /* next received byte; only when PIC_RX_READY() */
#if defined(FUZZYTRACK_BENCH)
void pic_tx_discard(void); /* bench: drop the queued TX bytes */
#endif

/* Fixed bank-0 addresses of the HAL's globals on the 16F877A, after the
 * portable logic's (src/fw_ram.h explains why). */
#define PIC_RAM_RX_HEAD (FW_RAM_HAL_FIRST + 0)
#define PIC_RAM_RX_TAIL (FW_RAM_HAL_FIRST + 1)
#define PIC_RAM_TX_HEAD (FW_RAM_HAL_FIRST + 2)
#define PIC_RAM_TX_TAIL (FW_RAM_HAL_FIRST + 3)
#define PIC_RAM_RX_LOST (FW_RAM_HAL_FIRST + 4)
#define PIC_RAM_ISR_NEXT (FW_RAM_HAL_FIRST + 5)
#define PIC_RAM_PORTB_SHADOW (FW_RAM_HAL_FIRST + 6)
#define PIC_RAM_RX_BUF (FW_RAM_HAL_FIRST + 7) /* PIC_RX_SIZE bytes */
#define PIC_RAM_TX_BUF (PIC_RAM_RX_BUF + 8)   /* PIC_TX_SIZE bytes */
#define PIC_RAM_END (PIC_RAM_TX_BUF + 8)
typedef char pic_check_ram_map[(PIC_RAM_END <= FW_RAM_BANK0_END) ? 1 : -1];

/* RX ring indices (ISR writes head, main loop tail). */
FW_AT(PIC_RAM_RX_HEAD) extern volatile uint8_t pic_rx_head;
FW_AT(PIC_RAM_RX_TAIL) extern volatile uint8_t pic_rx_tail;
#define PIC_RX_READY() (pic_rx_head != pic_rx_tail)

/* PIC16F877A: what PORTB should hold; every write to the STEP/DIR/mode pins
 * sets a bit here and copies the byte to PORTB (pic_pins.h: no
 * read-modify-write of the port). Written in the ISR and, before interrupts
 * run, by the init code. */
#if defined(PIC_FAMILY_PIC14)
FW_AT(PIC_RAM_PORTB_SHADOW) extern uint8_t pic_portb_shadow;
#endif

/* Bytes lost to a full RX ring or a UART overrun since start (wraps); a HAL
 * diagnostic, not part of the protocol's counters. */
FW_AT(PIC_RAM_RX_LOST) extern uint8_t pic_rx_lost;

#endif /* FUZZYTRACK_PIC_BOARD_H */
