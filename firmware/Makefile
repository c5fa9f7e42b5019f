# fuzzytrack firmware.
#
# Host (gcc; the portable logic with the logging HAL of hal/host/):
#   make -C firmware host-test   unit tests under -fsanitize=undefined,address
#   make -C firmware host-lib    build/host/libfwhost.so for the Python virtual robot
# PIC (SDCC; pic.mk):
#   make -C firmware TARGET=16f877a|18f4550 [TABLES=dir]
#
# TABLES is the folder holding the generated fuzzy_tables.c/.h (default
# generated/). When it has no fuzzy_tables.c, the HOST build links the
# test-only double tests/fis_eval_double.c instead and says so; the PIC build
# needs the real tables.

TABLES ?= generated
BUILD ?= build
HOST_BUILD := $(BUILD)/host

HOST_CC ?= gcc
HOST_WARN := -std=c99 -Wall -Wextra -Werror -pedantic -Wshadow -Wconversion -Wno-sign-conversion
HOST_INC := -Isrc -Iinclude -Ihal/host -I$(TABLES)
SAN := -fsanitize=undefined,address -fno-sanitize-recover=all -fno-omit-frame-pointer

PORTABLE_SRC := src/protocol.c src/control.c src/stepper.c src/watchdog.c src/app.c
# Every header the host builds can include: a change to any of them (or to the
# generated tables' header, added below) rebuilds the library and the tests.
PORTABLE_HDR := $(wildcard src/*.h include/*.h)
HOST_HAL_SRC := hal/host/hal_host.c
HOST_HAL_HDR := $(wildcard hal/host/*.h)

FIS_TABLES_SRC := $(wildcard $(TABLES)/fuzzy_tables.c)
ifeq ($(FIS_TABLES_SRC),)
FIS_SRC := tests/fis_eval_double.c
FIS_KIND := double
# The double's stand-in for the generated header (same names; tests/double/).
HOST_INC += -Itests/double
PORTABLE_HDR += tests/double/fuzzy_tables.h
else
FIS_SRC := $(FIS_TABLES_SRC)
FIS_KIND := tables
# control.c includes the generated header (sizes, FIS_OUT_* indices).
PORTABLE_HDR += $(wildcard $(TABLES)/*.h)
endif
FIS_DEFS := -DFWHOST_FIS_$(FIS_KIND)=1
# The identify reply names the tables: the first 4 bytes of sha256(fuzzy_tables.c
# or the test double), which the host side computes the same way.
TABLES_HASH := $(shell sha256sum $(FIS_SRC) | cut -c1-8)
# FRAMED_ONLY=1: legacy bytes are ignored from reset (PROTOCOL.md, "Framed-only mode").
FRAMED_ONLY ?= 0
FW_DEFS := -DFW_TABLES_HASH=0x$(TABLES_HASH)UL -DFW_FRAMED_ONLY=$(FRAMED_ONLY)

.PHONY: all host-test host-lib host-clean fis-kind
.DEFAULT_GOAL := $(if $(TARGET),pic,host-lib)

all: host-lib

fis-kind:
	@echo $(FIS_KIND)

$(HOST_BUILD):
	mkdir -p $@

# Rebuild when the configuration changes even if no file is newer than the last
# build: the fis_eval source switches (double <-> tables, another TABLES folder
# with older files), or the compiler, include path or defines (FRAMED_ONLY, the
# tables' hash) differ. The stamp is rewritten only when its content differs,
# so an unchanged configuration rebuilds nothing. The Makefile itself is a
# prerequisite too (a changed rule or flag).
FIS_STAMP := $(HOST_BUILD)/fis-src.stamp
HOST_CONFIG := $(FIS_SRC) $(HOST_CC) $(HOST_WARN) $(HOST_INC) $(FIS_DEFS) $(FW_DEFS)
$(FIS_STAMP): FORCE | $(HOST_BUILD)
	@echo '$(HOST_CONFIG)' | cmp -s - $@ || echo '$(HOST_CONFIG)' > $@

.PHONY: FORCE
FORCE:

# Unit tests: sanitizers on, every warning an error.
$(HOST_BUILD)/test_fw: tests/test_fw.c $(FIS_STAMP) $(PORTABLE_SRC) $(HOST_HAL_SRC) $(FIS_SRC) $(PORTABLE_HDR) $(HOST_HAL_HDR) Makefile | $(HOST_BUILD)
	@if [ "$(FIS_KIND)" = double ]; then echo "note: no $(TABLES)/fuzzy_tables.c: host tests use the test double tests/fis_eval_double.c"; fi
	$(HOST_CC) $(HOST_WARN) -O1 -g $(SAN) $(HOST_INC) $(FIS_DEFS) $(FW_DEFS) -o $@ tests/test_fw.c $(PORTABLE_SRC) $(HOST_HAL_SRC) $(FIS_SRC)

# The same tests against a framed-only build (FW_FRAMED_ONLY=1): the vectors with
# legacy bytes do not apply; test_fw runs its framed-only checks instead.
$(HOST_BUILD)/test_fw_framed: tests/test_fw.c $(FIS_STAMP) $(PORTABLE_SRC) $(HOST_HAL_SRC) $(FIS_SRC) $(PORTABLE_HDR) $(HOST_HAL_HDR) Makefile | $(HOST_BUILD)
	$(HOST_CC) $(HOST_WARN) -O1 -g $(SAN) $(HOST_INC) $(FIS_DEFS) -DFW_TABLES_HASH=0x$(TABLES_HASH)UL -DFW_FRAMED_ONLY=1 -o $@ tests/test_fw.c $(PORTABLE_SRC) $(HOST_HAL_SRC) $(FIS_SRC)

host-test: $(HOST_BUILD)/test_fw $(HOST_BUILD)/test_fw_framed
	$(HOST_BUILD)/test_fw protocol/vectors.txt
	$(HOST_BUILD)/test_fw_framed --framed-only

# Shared library for ctypes (no sanitizers: they would need preloading into Python).
$(HOST_BUILD)/libfwhost.so: $(FIS_STAMP) $(PORTABLE_SRC) $(HOST_HAL_SRC) $(FIS_SRC) $(PORTABLE_HDR) $(HOST_HAL_HDR) Makefile | $(HOST_BUILD)
	@if [ "$(FIS_KIND)" = double ]; then echo "warning: no $(TABLES)/fuzzy_tables.c: libfwhost.so links the TEST DOUBLE of fis_eval (tests/fis_eval_double.c), not a fuzzy controller"; fi
	$(HOST_CC) $(HOST_WARN) -O2 -fPIC -shared $(HOST_INC) $(FIS_DEFS) $(FW_DEFS) -o $@ $(PORTABLE_SRC) $(HOST_HAL_SRC) $(FIS_SRC)
	echo $(FIS_KIND) > $(HOST_BUILD)/libfwhost.fis

host-lib: $(HOST_BUILD)/libfwhost.so

host-clean:
	rm -rf $(HOST_BUILD)

# PIC targets (TARGET=16f877a|18f4550) live in pic.mk.
ifneq ($(wildcard pic.mk),)
include pic.mk
endif
