/*
 * pic_fis_ram.h - where the generated interpolation keeps its state on the
 * PICs (pre-included into every PIC compile by pic.mk).
 *
 * fuzzy_tables.c places its FIS_RAM_BYTES bytes of file-scope state with
 * FIS_RAM_AT(offset); here they go to fixed addresses in bank 0, right after
 * the HAL's globals (pic_board.h, checked in hal_pic.c), so SDCC knows their
 * bank and omits most bank selects (src/fw_ram.h explains why that matters).
 */
#ifndef FUZZYTRACK_PIC_FIS_RAM_H
#define FUZZYTRACK_PIC_FIS_RAM_H

#if defined(__SDCC_pic14)
#define FW_RAM_FIS_FIRST 0x5D
#define FIS_RAM_AT(offset) __at(FW_RAM_FIS_FIRST + (offset))
#endif
/* Not on the PIC18: SDCC 4.2.0's pic16 port emits every static __at variable
 * twice ("Duplicate label"), so there the linker places them. */

#endif /* FUZZYTRACK_PIC_FIS_RAM_H */
