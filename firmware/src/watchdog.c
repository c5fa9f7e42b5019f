/*
 * watchdog.c - link watchdog state (logic: the macros of watchdog.h, expanded in app.c).
 */
#include "watchdog.h"

FW_AT(FW_RAM_WD_COUNT) volatile uint8_t wd_count;
FW_AT(FW_RAM_WD_EVENTS) volatile uint8_t wd_events;
