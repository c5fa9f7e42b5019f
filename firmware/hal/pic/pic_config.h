/*
 * pic_config.h - configuration words of the fuzzytrack PIC firmware.
 * Included by exactly one linked file, the one with main(): main_pic.c or
 * bench_pic.c (SDCC pic16 looks for "#pragma config XINST=OFF" in the
 * module that holds main()).
 */
#ifndef FUZZYTRACK_PIC_CONFIG_H
#define FUZZYTRACK_PIC_CONFIG_H

#include "pic_board.h"

/* HS oscillator (20 MHz crystal), watchdog timer off (the link watchdog is
 * in software), power-up timer on, brown-out reset ON, low-voltage
 * programming off (frees RB3 on the 16F877A and RB5 on the 18F4550 as plain
 * I/O), no code protection.
 *
 * Brown-out reset: the motors share the supply, and a stall or start can
 * pull it down; below the chip's rated voltage for 20 MHz the core may run
 * wrong code with the drivers enabled. With BOR the chip is held in reset
 * (outputs high-impedance, the drivers' OUTPUT ENABLE pulled up = released,
 * pic_board.h) until the supply is back, then restarts cleanly. Trip point:
 * 16F877A VBOR 3.65..4.35 V (fixed); 18F4550 BORV = 1, 4.33 V nominal (the
 * part needs >= 4.2 V at 20 MHz). */
#if defined(__SDCC_pic14)
static __code uint16_t __at(_CONFIG) pic_config_word =
    _HS_OSC & _WDT_OFF & _PWRTE_ON & _BOREN_ON & _LVP_OFF & _CPD_OFF & _WRT_OFF & _DEBUG_OFF & _CP_OFF;
#elif defined(__SDCC_pic16) || defined(__XC8)
#if defined(__SDCC_pic16) || defined(_18F4550)
/* HS without PLL, CPU clock = Fosc / 1; USB regulator off; PORTB<4:0>
 * digital at reset; MCLR pin enabled; extended instruction set off (SDCC
 * generates the legacy instruction set). */
#pragma config PLLDIV = 5, CPUDIV = OSC1_PLL2, USBDIV = 1
#pragma config FOSC = HS, FCMEN = OFF, IESO = OFF
#pragma config PWRT = ON, BOR = ON, BORV = 1, VREGEN = OFF
#pragma config WDT = OFF
#pragma config MCLRE = ON, LPT1OSC = OFF, PBADEN = OFF, CCP2MX = ON
#pragma config STVREN = ON, LVP = OFF, ICPRT = OFF, XINST = OFF
#pragma config CP0 = OFF, CP1 = OFF, CP2 = OFF, CP3 = OFF, CPB = OFF, CPD = OFF
#pragma config WRT0 = OFF, WRT1 = OFF, WRT2 = OFF, WRT3 = OFF, WRTB = OFF, WRTC = OFF, WRTD = OFF
#pragma config EBTR0 = OFF, EBTR1 = OFF, EBTR2 = OFF, EBTR3 = OFF, EBTRB = OFF
#else
#pragma config FOSC = HS, WDTE = OFF, PWRTE = ON, BOREN = ON, LVP = OFF, CPD = OFF, WRT = OFF, CP = OFF
#endif
#endif

#endif /* FUZZYTRACK_PIC_CONFIG_H */
