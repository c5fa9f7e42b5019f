# pic.mk - PIC builds of the fuzzytrack firmware with SDCC (included from
# firmware/Makefile).
#
#   make -C firmware TARGET=16f877a            # -> build/16f877a/fw.hex (+ fw.cod, fw.map)
#   make -C firmware TARGET=18f4550 TABLES=dir # fuzzy tables from dir/fuzzy_tables.{h,c}
#   make -C firmware TARGET=16f877a BENCH=1    # -> build/16f877a-bench/fw.hex (cycle bench)
#   make -C firmware TARGET=16f877a FRAMED_ONLY=1  # -> build/16f877a-framed/ (legacy bytes ignored)
#   make -C firmware pic-all                   # both targets
#   make -C firmware pic-clean
#
# The compiler comes from the fuzzytrack toolchain prefix
# (bash firmware/toolchain/install.sh), else from PATH; override with SDCC=.
# All variables and targets here are prefixed PIC_/pic- so they do not clash
# with the host build in Makefile.

FUZZYTRACK_PIC_PREFIX ?= /opt/fuzzytrack-pic
SDCC ?= $(firstword $(wildcard $(FUZZYTRACK_PIC_PREFIX)/bin/sdcc) sdcc)
TABLES ?= generated
BENCH ?= 0

PIC_TARGETS := 16f877a 18f4550

# `make -C firmware TARGET=...` builds the hex even though the host
# Makefile's first rule comes first.
ifneq ($(strip $(TARGET)),)
.DEFAULT_GOAL := pic
endif

PIC_TARGET := $(strip $(TARGET))
ifeq ($(PIC_TARGET),16f877a)
PIC_ARCH := -mpic14 -p16f877a
else ifeq ($(PIC_TARGET),18f4550)
PIC_ARCH := -mpic16 -p18f4550
else
PIC_ARCH :=
endif

FRAMED_ONLY ?= 0
PIC_FRAMED_SUFFIX := $(if $(filter 1,$(FRAMED_ONLY)),-framed,)

ifeq ($(BENCH),1)
PIC_BUILD := build/$(PIC_TARGET)-bench$(PIC_FRAMED_SUFFIX)
PIC_MAIN := hal/pic/bench_pic.c
PIC_DEFS := -DFUZZYTRACK_BENCH=1
else
PIC_BUILD := build/$(PIC_TARGET)$(PIC_FRAMED_SUFFIX)
PIC_MAIN := hal/pic/main_pic.c
PIC_DEFS :=
endif

# Portable logic (the host Makefile's PORTABLE_SRC list, else all of src/),
# the generated tables, the PIC HAL.
PIC_APP_SRCS := $(if $(PORTABLE_SRC),$(PORTABLE_SRC),$(wildcard src/*.c))
PIC_TABLE_SRCS := $(TABLES)/fuzzy_tables.c
PIC_HAL_SRCS := hal/pic/hal_pic.c $(PIC_MAIN)
PIC_SRCS := $(PIC_APP_SRCS) $(PIC_TABLE_SRCS) $(PIC_HAL_SRCS)
PIC_OBJS := $(addprefix $(PIC_BUILD)/obj/,$(notdir $(PIC_SRCS:.c=.o)))
PIC_HEADERS := $(wildcard include/*.h src/*.h hal/pic/*.h $(TABLES)/*.h)

# --use-non-free: the device headers/libraries (Microchip-derived) live in
# SDCC's non-free tree. --std-c99: the C subset shared with XC8.
# -Wa,-w1: gpasm prints warnings and errors but not its informational
# messages (pic16 code has one per access-bank instruction).
# HAL_TARGET_PINS: hal.h includes hal/pic/pic_pins.h, which makes hal_step()
# and hal_dir() single-instruction pin writes (no call from the interrupt).
# FIS_EVAL_Q_ONLY: the generated tables build only fis_eval_q() (no pointer
# wrappers, unused on the chip). pic_fis_ram.h (pre-included): the
# interpolation's state at fixed addresses (FIS_RAM_AT).
PIC_FIS_RAM := --include hal/pic/pic_fis_ram.h
# The identify reply's tables hash: first 4 bytes of sha256(fuzzy_tables.c)
# (PROTOCOL.md); FRAMED_ONLY=1 builds a chip that ignores legacy bytes from reset.
PIC_TABLES_HASH := $(shell sha256sum $(PIC_TABLE_SRCS) 2>/dev/null | cut -c1-8)
PIC_FW_DEFS := -DFW_TABLES_HASH=0x$(if $(PIC_TABLES_HASH),$(PIC_TABLES_HASH),0)UL -DFW_FRAMED_ONLY=$(if $(filter 1,$(FRAMED_ONLY)),1,0)
PIC_CFLAGS := $(PIC_ARCH) --use-non-free --std-c99 -Wa,-w1 $(PIC_DEFS) $(PIC_FW_DEFS) '-DHAL_TARGET_PINS="pic_pins.h"' \
	-DFIS_EVAL_Q_ONLY $(PIC_FIS_RAM) \
	-Iinclude -Isrc -I$(TABLES) -Ihal/pic $(PIC_EXTRA_CFLAGS)
# -Wl,-m: gplink writes fw.map (section sizes, symbol addresses).
PIC_LDFLAGS := $(PIC_ARCH) --use-non-free -Wl,-m

vpath %.c src $(TABLES) hal/pic

.PHONY: pic pic-all pic-clean pic-check-target pic-check-tools pic-info

pic: pic-check-target pic-check-tools $(PIC_BUILD)/fw.hex

pic-all:
	@set -e; for t in $(PIC_TARGETS); do $(MAKE) --no-print-directory TARGET=$$t BENCH=$(BENCH) TABLES=$(TABLES) pic; done

pic-check-target:
	@if [ -z "$(PIC_ARCH)" ]; then \
	  echo "pic.mk: TARGET must be one of: $(PIC_TARGETS) (got '$(PIC_TARGET)')" >&2; exit 2; fi
	@if [ ! -f "$(PIC_TABLE_SRCS)" ]; then \
	  echo "pic.mk: $(PIC_TABLE_SRCS) missing: generate the fuzzy tables first, or pass TABLES=<dir>" >&2; exit 2; fi

pic-check-tools:
	@command -v $(SDCC) >/dev/null 2>&1 || { \
	  echo "pic.mk: SDCC '$(SDCC)' not found: run 'bash firmware/toolchain/install.sh' (or pass SDCC=...)" >&2; exit 2; }
	@command -v gplink >/dev/null 2>&1 || { \
	  echo "pic.mk: gplink (gputils) not found: run 'bash firmware/toolchain/install.sh'" >&2; exit 2; }

pic-info:
	@echo "TARGET=$(PIC_TARGET) SDCC=$(SDCC) TABLES=$(TABLES) BENCH=$(BENCH)"
	@echo "sources: $(PIC_SRCS)"

# Rebuild everything when the target, tables dir, compiler or flags change
# (the object names do not depend on them). The stamp is rewritten only when
# its content differs, so an unchanged configuration rebuilds nothing.
PIC_CONFIG := $(PIC_TARGET) $(abspath $(TABLES)) $(SDCC) $(PIC_CFLAGS) $(PIC_LDFLAGS)
PIC_STAMP := $(PIC_BUILD)/build-config.txt

$(PIC_STAMP): pic-force | $(PIC_BUILD)/obj
	@printf '%s\n' '$(PIC_CONFIG)' | cmp -s - $@ 2>/dev/null || printf '%s\n' '$(PIC_CONFIG)' >$@

.PHONY: pic-force
pic-force:

$(PIC_BUILD)/obj/%.o: %.c $(PIC_HEADERS) $(PIC_STAMP) | $(PIC_BUILD)/obj
	$(SDCC) $(PIC_CFLAGS) -c $< -o $@

# On the pic14 the start-up does not copy initialised data (hal_pic.c,
# _sdcc_gsinit_startup): refuse an image that has any.
$(PIC_BUILD)/fw.hex: $(PIC_OBJS)
	$(SDCC) $(PIC_LDFLAGS) -o $@ $(PIC_OBJS)
	@if [ "$(PIC_TARGET)" = 16f877a ] && grep -Eq '^[[:space:]]*[^[:space:]]+[[:space:]]+idata[[:space:]]' $(PIC_BUILD)/fw.map; then \
	  echo "pic.mk: $(PIC_BUILD)/fw.map has initialised data (an idata section), which the pic14 start-up in hal/pic/hal_pic.c does not copy: set it in an init function instead" >&2; \
	  rm -f $@; exit 1; fi
	@echo "pic.mk: built $@ ($(PIC_TARGET), tables from $(TABLES))"

$(PIC_BUILD)/obj:
	mkdir -p $@

pic-clean:
	rm -rf $(addprefix build/,$(PIC_TARGETS) $(addsuffix -bench,$(PIC_TARGETS)) $(addsuffix -framed,$(PIC_TARGETS)) $(addsuffix -bench-framed,$(PIC_TARGETS)))
