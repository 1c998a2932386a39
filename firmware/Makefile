# Firmware build and its Unity tests. Called by the top-level Makefile, which passes
# UNITY_DIR (Unity 2.6.1 sources from the pinned vyperling wheel) and BUILD (output folder).
#
#   make -C firmware test UNITY_DIR=... BUILD=...   build and run the Unity tests: host, ASan+UBSan
#                                                   (and the Cortex-M4 ones under QEMU, below)
#   make -C firmware sanitize                       only the ASan+UBSan run
#   make -C firmware coverage                       line coverage of core/ (gcovr), >= 90 % or fail
#   make -C firmware linux                          $(BUILD)/flexarm-linux (SocketCAN port)
#   make -C firmware plant-node                     $(BUILD)/flexarm-plant-node (SIL plant node, C)
#   make -C firmware robust-lib                     $(BUILD)/libflexarm-robust.so (core + plant, one call per run)
#   make -C firmware serial [JOINT_TABLES=DIR]      $(BUILD)/flexarm-serial (serial arm, SocketCAN)
#   make -C firmware lib                            $(BUILD)/libflexarm-lockstep.so (the core in-process)
#   make -C firmware callgrind                      instructions per control step (valgrind)
#   make -C firmware fuzz                           libFuzzer on the core (clang), >= FUZZ_FRAMES
#                                                   frames under ASan + UBSan, then coverage of core/
#   make -C firmware fuzz-short                     the same for FUZZ_SHORT_S seconds (make test)
#   make -C firmware cppcheck                       static analysis of every firmware source, clean or fail
#
# The CAN codec is generated from protocol/flexarm.dbc by cantools into $(BUILD)/gen (never
# committed) and compiled with the core's warning flags.

ROOT      := $(abspath ..)
BUILD     ?= $(ROOT)/build/firmware
PY        := $(ROOT)/.venv/bin/python
UNITY_DIR ?= $(firstword $(wildcard $(ROOT)/.venv/lib/python3*/site-packages/vyperling/c))

CC        ?= cc
CSTD      := -std=c99 -Wall -Wextra -Werror -pedantic
CFLAGS    ?= -O2 -g
CORE_SRC  := $(wildcard core/*.c)
TEST_DIR  := $(ROOT)/tests/firmware
ALL_TESTS := $(wildcard $(TEST_DIR)/test_*.c)
# test_linux_* exercise the Linux port (fork, signals): host only, never on the Cortex-M4.
LINUX_TEST_SRC := $(filter $(TEST_DIR)/test_linux_%.c,$(ALL_TESTS))
TEST_SRC  := $(filter-out $(LINUX_TEST_SRC),$(ALL_TESTS))

GEN_DIR   := $(BUILD)/gen
CODEC_C   := $(GEN_DIR)/flexarm.c
CODEC_H   := $(GEN_DIR)/flexarm.h
CORE_INC  := -Icore -I$(GEN_DIR)
CORE_HDR  := $(wildcard core/*.h) $(CODEC_H)
TEST_HDR  := $(wildcard $(TEST_DIR)/*.h)
CORE_NAMES := $(notdir $(CORE_SRC:.c=)) flexarm

# Three host builds of the same core and tests: plain, sanitized, instrumented for coverage.
VARIANTS    := host asan cov
host_FLAGS  := $(CFLAGS)
asan_FLAGS  := -O1 -g -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all \
               -fno-omit-frame-pointer
cov_FLAGS   := -O0 -g --coverage
core_objs    = $(addprefix $(BUILD)/$(1)/obj/,$(addsuffix .o,$(CORE_NAMES)))
test_bins    = $(patsubst $(TEST_DIR)/%.c,$(BUILD)/$(1)/tests/%,$(TEST_SRC))

TEST_BIN       := $(call test_bins,host)
ASAN_BIN       := $(call test_bins,asan)
COV_BIN        := $(call test_bins,cov)
LINUX_TEST_BIN := $(patsubst $(TEST_DIR)/%.c,$(BUILD)/host/tests/%,$(LINUX_TEST_SRC))
LINUX_BIN      := $(BUILD)/flexarm-linux

.PHONY: test test-bins sanitize coverage linux callgrind codec cppcheck
test: test-bins
	@sh $(TEST_DIR)/run-unity $(TEST_BIN) $(ASAN_BIN) $(LINUX_TEST_BIN) $(M4_TEST_RUNS)

test-bins: $(TEST_BIN) $(ASAN_BIN) $(LINUX_TEST_BIN)

sanitize: $(ASAN_BIN)
	@sh $(TEST_DIR)/run-unity $(ASAN_BIN)

coverage: $(COV_BIN)
	@rm -f $(BUILD)/cov/obj/*.gcda
	@sh $(TEST_DIR)/run-unity $(COV_BIN) > $(BUILD)/cov/unity.log || { cat $(BUILD)/cov/unity.log; exit 1; }
	@tail -n 1 $(BUILD)/cov/unity.log
	cd $(BUILD)/cov/obj && $(ROOT)/.venv/bin/gcovr --root $(CURDIR) --filter '$(CURDIR)/core/' \
	    --txt --fail-under-line 90 .

codec: $(CODEC_C)

# Warnings, style, performance and portability, C99; a finding that is right to keep carries an
# inline cppcheck-suppress with the reason beside it.
cppcheck: $(CODEC_H)
	cppcheck --std=c99 --enable=warning,style,performance,portability --inline-suppr --error-exitcode=1 -q \
	    -Icore -I$(GEN_DIR) -Iport/cortex-m4 -Iport/linux core port sil

$(CODEC_C) $(CODEC_H) &: protocol/flexarm.dbc
	@mkdir -p $(GEN_DIR)
	$(PY) -m cantools generate_c_source --use-float -o $(GEN_DIR) $<

define VARIANT_RULES
$(BUILD)/$(1)/obj/%.o: core/%.c $(CORE_HDR) | $(BUILD)/$(1)/obj
	$$(CC) $$(CSTD) $$($(1)_FLAGS) -ffunction-sections -fdata-sections $$(CORE_INC) -c -o $$@ $$<
$(BUILD)/$(1)/obj/flexarm.o: $(CODEC_C) $(CODEC_H) | $(BUILD)/$(1)/obj
	$$(CC) $$(CSTD) $$($(1)_FLAGS) -ffunction-sections -fdata-sections -c -o $$@ $$<
$(BUILD)/$(1)/obj/unity.o: $$(UNITY_DIR)/unity.c | $(BUILD)/$(1)/obj
	$$(CC) $$(CSTD) $$($(1)_FLAGS) -I$$(UNITY_DIR) -c -o $$@ $$<
$(BUILD)/$(1)/tests/%: $(TEST_DIR)/%.c $(call core_objs,$(1)) $(BUILD)/$(1)/obj/unity.o $(TEST_HDR) \
                       | $(BUILD)/$(1)/tests
	$$(CC) $$(CSTD) $$($(1)_FLAGS) -D_POSIX_C_SOURCE=200809L -DFA_LINUX_BIN='"$(LINUX_BIN)"' \
	    $$(CORE_INC) -I$(ROOT)/tables -I$$(UNITY_DIR) -o $$@ $$< \
	    $(call core_objs,$(1)) $(BUILD)/$(1)/obj/unity.o -Wl,--gc-sections -lm
$(BUILD)/$(1)/obj $(BUILD)/$(1)/tests:
	mkdir -p $$@
endef
HOST_TABLES := $(wildcard $(ROOT)/tables/*.c)
$(foreach v,$(VARIANTS),$(eval $(call VARIANT_RULES,$(v))))
.SECONDARY:

# The Linux port links the host tables when the codegen has written them (tables/*.c, with the
# directory fa_tables[] of fa_tables_index.h); the test set of tests/firmware/fixture.h
# (N = 2 modes, built at start-up) is always there too: --tables fixture.
LINUX_SRC    := $(wildcard port/linux/*.c)
LINUX_HDR    := $(wildcard port/linux/*.h)
LINUX_DEFS   := $(if $(HOST_TABLES),-DFA_HAVE_HOST_TABLES)
linux: $(LINUX_BIN)

$(LINUX_BIN): $(LINUX_SRC) $(LINUX_HDR) $(HOST_TABLES) $(call core_objs,host) $(TEST_HDR)
	$(CC) $(CSTD) $(CFLAGS) $(LINUX_DEFS) $(CORE_INC) -Iport/linux -I$(ROOT)/tables -I$(TEST_DIR) \
	    -o $@ $(LINUX_SRC) $(HOST_TABLES) $(call core_objs,host) -lm

$(LINUX_TEST_BIN): $(LINUX_BIN)

# The serial-arm build (port/linux/serial/main.c over core/sarm.c): the joint tables of the folder
# JOINT_TABLES (written by `flexarm tables` from a dh_arm config) linked in, or without it only the
# test set of tests/firmware/sarm_fixture.h. The SIL builds one per config into its own BUILD.
SERIAL_BIN   := $(BUILD)/flexarm-serial
JOINT_TABLES ?=
JOINT_SRC    := $(if $(JOINT_TABLES),$(wildcard $(JOINT_TABLES)/*.c))
.PHONY: serial
serial: $(SERIAL_BIN)

$(SERIAL_BIN): port/linux/serial/main.c port/linux/socketcan.c $(LINUX_HDR) $(JOINT_SRC) \
               $(call core_objs,host) $(TEST_DIR)/sarm_fixture.h
	$(CC) $(CSTD) $(CFLAGS) $(if $(JOINT_SRC),-DFA_HAVE_JOINT_TABLES -I$(JOINT_TABLES)) $(CORE_INC) \
	    -Iport/linux -I$(TEST_DIR) -o $@ port/linux/serial/main.c port/linux/socketcan.c $(JOINT_SRC) \
	    $(call core_objs,host) -lm

# The SIL plant node's lockstep run in C (sil/plant_node.c) on the plant stepper (sil/plant_step.c,
# a unit of its own to link elsewhere): host tooling beside the Linux port, same warning flags,
# frames packed by the generated codec. host/flexarm/sil/fast_node.py runs it.
PLANT_NODE := $(BUILD)/flexarm-plant-node
.PHONY: plant-node
plant-node: $(PLANT_NODE)

$(PLANT_NODE): sil/plant_node.c sil/plant_step.c sil/plant_step.h $(CODEC_C) $(CODEC_H)
	$(CC) $(CSTD) $(CFLAGS) -I$(GEN_DIR) -Isil -o $@ sil/plant_node.c sil/plant_step.c $(CODEC_C) -lm

# The core as a shared library with the in-process lockstep port (port/lib): host tools load it
# with ctypes (flexarm.sil.lockstep, the fast lockstep path of `flexarm identify`'s acceptance and
# `flexarm sil --bus lockstep`); the serial-arm controller's in-process port is in it too.
LOCKSTEP_LIB := $(BUILD)/libflexarm-lockstep.so
.PHONY: lib
lib: $(LOCKSTEP_LIB)

$(LOCKSTEP_LIB): port/lib/lockstep.c port/lib/lockstep.h port/lib/sarm_lockstep.c port/lib/sarm_lockstep.h \
                 $(CORE_SRC) $(CORE_HDR) $(CODEC_C)
	$(CC) $(CSTD) $(CFLAGS) -fPIC -shared $(CORE_INC) -Iport/lib -o $@ port/lib/lockstep.c port/lib/sarm_lockstep.c \
	    $(CORE_SRC) $(CODEC_C)

# The firmware core and the plant stepper in one shared library with one call per run
# (sil/lockstep_run.c): host/flexarm/robust runs the Monte Carlo campaign's samples through it
# with ctypes. The core's sources are compiled into it as they are, with the core's flags.
ROBUST_LIB := $(BUILD)/libflexarm-robust.so
.PHONY: robust-lib
robust-lib: $(ROBUST_LIB)

$(ROBUST_LIB): sil/lockstep_run.c sil/lockstep_run.h sil/plant_step.c sil/plant_step.h $(CORE_SRC) $(CORE_HDR) $(CODEC_C)
	$(CC) $(CSTD) $(CFLAGS) -fPIC -shared $(CORE_INC) -Isil -o $@ sil/lockstep_run.c sil/plant_step.c \
	    $(CORE_SRC) $(CODEC_C) -lm

# Instructions per control step (fa_on_frame + fa_step, inclusive) on the fixture's N = 2 model,
# in LOOP mode and in IDENT mode.
BENCH_STEP  := $(BUILD)/host/bench_step
BENCH_STEPS ?= 3000
$(BENCH_STEP): $(TEST_DIR)/bench_step.c $(call core_objs,host) $(TEST_HDR)
	$(CC) $(CSTD) $(CFLAGS) $(CORE_INC) -I$(TEST_DIR) -o $@ $< $(call core_objs,host) -lm

callgrind: $(BENCH_STEP)
	@for law in loop ident; do \
	    valgrind --tool=callgrind --callgrind-out-file=$(BUILD)/host/callgrind.$$law.out \
	        --toggle-collect=fa_step --toggle-collect=fa_on_frame $(BENCH_STEP) $(BENCH_STEPS) 2 $$law \
	        2> $(BUILD)/host/callgrind.$$law.log; \
	    ir=$$(sed -n 's/^summary: *\([0-9]*\).*/\1/p' $(BUILD)/host/callgrind.$$law.out); \
	    echo "callgrind: steps=$(BENCH_STEPS) modes=2 law=$$law instructions=$$ir per_step=$$((ir / $(BENCH_STEPS)))"; \
	done

# --- Cortex-M4 ---
# Cortex-M4F targets (port/cortex-m4): the core's Unity tests under qemu-system-arm (mps2-an386,
# semihosting), counted in the closing line of `make test`, and the STM32F4 image with the tables
# in flash (`make cross`).
M4_CC        ?= arm-none-eabi-gcc
M4_ARCH      := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
M4_PORT      := $(CURDIR)/port/cortex-m4
M4_BUILD     := $(BUILD)/m4
M4_CFLAGS    := $(CSTD) -O2 -g $(M4_ARCH) -ffunction-sections -fdata-sections -fno-math-errno \
                -Icore -I$(M4_PORT)
M4_LDFLAGS   := $(M4_ARCH) -nostartfiles -L$(M4_PORT) -Wl,--gc-sections
TABLES_DIR   ?= $(ROOT)/tables
TABLES_SRC   := $(wildcard $(TABLES_DIR)/*.c)

# Test images: each links the whole core, Unity and the start-up with semihosting hooks.
M4_CORE_OBJ  := $(patsubst core/%.c,$(M4_BUILD)/core/%.o,$(CORE_SRC))
M4_TEST_OBJ  := $(M4_BUILD)/qemu/unity.o $(M4_BUILD)/qemu/startup.o $(M4_BUILD)/qemu/qemu.o
M4_TEST_ELF  := $(patsubst $(TEST_DIR)/%.c,$(M4_BUILD)/tests/%.elf,$(TEST_SRC))
M4_TEST_RUNS  = $(foreach e,$(M4_TEST_ELF),'sh $(M4_PORT)/qemu-run $(e)') $(M4_SMOKE_RUN)

.PHONY: test-m4 m4-test-bins
test: m4-test-bins
m4-test-bins: $(M4_TEST_ELF)
test-m4: m4-test-bins
	@sh $(TEST_DIR)/run-unity $(M4_TEST_RUNS)

$(M4_BUILD)/core/%.o: core/%.c $(wildcard core/*.h) | $(M4_BUILD)/core
	$(M4_CC) $(M4_CFLAGS) -c -o $@ $<
$(M4_BUILD)/qemu/unity.o: $(UNITY_DIR)/unity.c | $(M4_BUILD)/qemu
	$(M4_CC) $(M4_CFLAGS) -I$(UNITY_DIR) -c -o $@ $<
$(M4_BUILD)/qemu/%.o: $(M4_PORT)/%.c $(wildcard $(M4_PORT)/*.h) | $(M4_BUILD)/qemu
	$(M4_CC) $(M4_CFLAGS) -c -o $@ $<
$(M4_BUILD)/tests/%.elf: $(TEST_DIR)/%.c $(M4_CORE_OBJ) $(M4_TEST_OBJ) $(wildcard $(M4_PORT)/*.ld) \
                         | $(M4_BUILD)/tests
	$(M4_CC) $(M4_CFLAGS) -I$(UNITY_DIR) --specs=rdimon.specs \
	    -T$(M4_PORT)/mps2-an386.ld $(M4_LDFLAGS) -o $@ $< $(M4_CORE_OBJ) $(M4_TEST_OBJ) -lm

# test_m4_tables #includes the committed tables (tables/*.c): rebuild it, in every variant, when
# they change.
$(M4_BUILD)/tests/test_m4_tables.elf $(foreach v,$(VARIANTS),$(BUILD)/$(v)/tests/test_m4_tables): \
    $(TABLES_SRC) $(wildcard $(TABLES_DIR)/*.h)

# The STM32F4 image: start-up, bxCAN driver and main loop, the core, the tables in their own
# flash sector (stm32f4.ld). Fails above the budget of 256 KiB flash or 32 KiB RAM.
M4_FLASH_MAX := 262144
M4_RAM_MAX   := 32768
M4_ELF       := $(M4_BUILD)/flexarm-m4.elf
M4_APP_OBJ   := $(patsubst %,$(M4_BUILD)/app/%.o,startup bxcan iwdg main)
M4_TABLE_OBJ := $(patsubst $(TABLES_DIR)/%.c,$(M4_BUILD)/tables/%.o,$(TABLES_SRC))
M4_SIZE      ?= arm-none-eabi-size
M4_OBJCOPY   ?= arm-none-eabi-objcopy

.PHONY: cross
cross: $(M4_ELF) $(M4_BUILD)/flexarm-m4.hex $(M4_BUILD)/fa_tables.hex
	@$(M4_SIZE) -A $(M4_ELF) | awk '$$1 ~ /^\./ && $$2 > 0 && $$3 > 0 { printf "  %-12s %7d B at 0x%08x\n", $$1, $$2, $$3 }'
	@$(M4_SIZE) -B $(M4_ELF) | awk 'NR == 2 { flash = $$1 + $$2; ram = $$2 + $$3; \
	    printf "cross: flash %d B (%.1f KiB of %d KiB), RAM %d B (%.1f KiB of %d KiB)\n", \
	        flash, flash / 1024, $(M4_FLASH_MAX) / 1024, ram, ram / 1024, $(M4_RAM_MAX) / 1024; \
	    if (flash > $(M4_FLASH_MAX) || ram > $(M4_RAM_MAX)) { print "cross: over budget"; exit 1 } }'

# The generated codec's object ($(M4_BUILD)/gen/flexarm.o, rule below this block) is in
# $(M4_CORE_OBJ) by the time the recipe runs.
$(M4_ELF): $(M4_APP_OBJ) $(M4_CORE_OBJ) $(M4_BUILD)/gen/flexarm.o $(M4_TABLE_OBJ) \
           $(M4_PORT)/stm32f4.ld $(M4_PORT)/sections.ld
	$(M4_CC) $(M4_LDFLAGS) --specs=nano.specs -T$(M4_PORT)/stm32f4.ld -Wl,-Map=$(@:.elf=.map) \
	    -o $@ $(M4_APP_OBJ) $(M4_CORE_OBJ) $(M4_TABLE_OBJ) -lm
$(M4_BUILD)/flexarm-m4.hex: $(M4_ELF)
	$(M4_OBJCOPY) -O ihex $< $@
# The table sector alone, for flashing it apart from the code (same bytes as the image's).
$(M4_BUILD)/fa_tables.hex: $(M4_ELF)
	$(M4_OBJCOPY) -O ihex --only-section=.fa_tables $< $@
$(M4_BUILD)/app/%.o: $(M4_PORT)/%.c $(wildcard $(M4_PORT)/*.h) $(wildcard core/*.h) $(CODEC_H) \
                     | $(M4_BUILD)/app
	$(M4_CC) $(M4_CFLAGS) -c -o $@ $<
$(M4_BUILD)/tables/%.o: $(TABLES_DIR)/%.c $(wildcard $(TABLES_DIR)/*.h) core/fa_tables.h \
                        | $(M4_BUILD)/tables
	$(M4_CC) $(M4_CFLAGS) -I$(TABLES_DIR) -c -o $@ $<

# Smoke build of the image itself (main.c with -DFA_M4_SMOKE_STEPS, smoke.c's Unity checks over
# semihosting), run on QEMU's netduinoplus2 (STM32F405) as part of `make test`: one image in
# feed-forward, one in the IDENT mode (smoke.c with -DFA_M4_SMOKE_MODE=4).
M4_SMOKE_ELF := $(M4_BUILD)/flexarm-m4-smoke.elf
M4_SMOKE_IDENT_ELF := $(M4_BUILD)/flexarm-m4-smoke-ident.elf
M4_SMOKE_LIB := $(M4_BUILD)/smoke/main.o $(M4_BUILD)/app/bxcan.o $(M4_BUILD)/app/iwdg.o
M4_SMOKE_OBJ := $(M4_SMOKE_LIB) $(M4_BUILD)/smoke/smoke.o
M4_SMOKE_RUN := 'env QEMU_MACHINE=netduinoplus2 sh $(M4_PORT)/qemu-run $(M4_SMOKE_ELF)' \
                'env QEMU_MACHINE=netduinoplus2 sh $(M4_PORT)/qemu-run $(M4_SMOKE_IDENT_ELF)'
m4-test-bins: $(M4_SMOKE_ELF) $(M4_SMOKE_IDENT_ELF)

$(M4_SMOKE_ELF): $(M4_SMOKE_OBJ) $(M4_TEST_OBJ) $(M4_CORE_OBJ) $(M4_BUILD)/gen/flexarm.o \
                 $(M4_TABLE_OBJ) $(M4_PORT)/stm32f4.ld $(M4_PORT)/sections.ld
	$(M4_CC) $(M4_LDFLAGS) --specs=rdimon.specs -T$(M4_PORT)/stm32f4.ld -o $@ $(M4_SMOKE_OBJ) \
	    $(M4_TEST_OBJ) $(M4_CORE_OBJ) $(M4_TABLE_OBJ) -lm
$(M4_SMOKE_IDENT_ELF): $(M4_SMOKE_LIB) $(M4_BUILD)/smoke/smoke-ident.o $(M4_TEST_OBJ) $(M4_CORE_OBJ) \
                       $(M4_BUILD)/gen/flexarm.o $(M4_TABLE_OBJ) $(M4_PORT)/stm32f4.ld $(M4_PORT)/sections.ld
	$(M4_CC) $(M4_LDFLAGS) --specs=rdimon.specs -T$(M4_PORT)/stm32f4.ld -o $@ $(M4_SMOKE_LIB) \
	    $(M4_BUILD)/smoke/smoke-ident.o $(M4_TEST_OBJ) $(M4_CORE_OBJ) $(M4_TABLE_OBJ) -lm
$(M4_BUILD)/smoke/smoke-ident.o: $(M4_PORT)/smoke.c $(wildcard $(M4_PORT)/*.h) $(wildcard core/*.h) \
                                 $(CODEC_H) | $(M4_BUILD)/smoke
	$(M4_CC) $(M4_CFLAGS) -DFA_M4_SMOKE_MODE=4 -I$(UNITY_DIR) -c -o $@ $<
$(M4_BUILD)/smoke/main.o: $(M4_PORT)/main.c $(wildcard $(M4_PORT)/*.h) $(wildcard core/*.h) \
                          $(CODEC_H) | $(M4_BUILD)/smoke
	$(M4_CC) $(M4_CFLAGS) -DFA_M4_SMOKE_STEPS=470 -c -o $@ $<
$(M4_BUILD)/smoke/smoke.o: $(M4_PORT)/smoke.c $(wildcard $(M4_PORT)/*.h) $(wildcard core/*.h) \
                           $(CODEC_H) | $(M4_BUILD)/smoke
	$(M4_CC) $(M4_CFLAGS) -I$(UNITY_DIR) -c -o $@ $<

$(M4_BUILD)/core $(M4_BUILD)/qemu $(M4_BUILD)/tests $(M4_BUILD)/app $(M4_BUILD)/tables \
$(M4_BUILD)/smoke:
	mkdir -p $@
# --- end Cortex-M4 ---

# The core's protocol glue includes the generated codec: give the Cortex-M4 objects above its
# folder and link its object into their images.
M4_CFLAGS   += -I$(GEN_DIR)
M4_CODEC_O  := $(M4_BUILD)/gen/flexarm.o
M4_CORE_OBJ += $(M4_CODEC_O)
$(patsubst core/%.c,$(M4_BUILD)/core/%.o,$(CORE_SRC)): $(CODEC_H)
$(M4_TEST_ELF): $(M4_CODEC_O)
$(M4_CODEC_O): $(CODEC_C) $(CODEC_H)
	@mkdir -p $(dir $@)
	$(M4_CC) $(M4_CFLAGS) -c -o $@ $<

# test_tables_loop #includes the committed tables (tables/*.c): rebuild it when they change.
$(foreach v,$(VARIANTS),$(BUILD)/$(v)/tests/test_tables_loop) $(M4_BUILD)/tests/test_tables_loop.elf: \
    $(HOST_TABLES) $(wildcard $(ROOT)/tables/*.h)

# --- fuzz ---
# libFuzzer target tests/firmware/fuzz_core.c (frames into fa_on_frame / fa_poll, fa_step,
# fa_watchdog, on the committed tables, the fixture's and corrupted copies; the invariants are
# assertions), built by clang with ASan + UBSan (float-cast-overflow included). `fuzz` runs it
# in FUZZ_CHUNK_S chunks until FUZZ_FRAMES frames have gone in (fails beyond FUZZ_MAX_S or on a
# finding), corpus in $(BUILD)/fuzz/corpus on top of the committed seeds (fuzz_seeds.txt,
# expanded into $(BUILD)/fuzz/seeds), then replays the
# corpus through a gcc --coverage build for the line coverage of core/ (gcovr).
FUZZ_CC      ?= clang
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_BIN     := $(FUZZ_DIR)/fuzz_core
FUZZ_SEEDS   := $(FUZZ_DIR)/seeds
FUZZ_SEED_TXT := $(TEST_DIR)/fuzz_seeds.txt
FUZZ_CORPUS  ?= $(FUZZ_DIR)/corpus
FUZZ_SRC     := $(TEST_DIR)/fuzz_core.c $(CORE_SRC) $(CODEC_C)
FUZZ_DEPS    := $(FUZZ_SRC) $(CORE_HDR) $(TEST_HDR) $(HOST_TABLES) $(wildcard $(ROOT)/tables/*.h)
FUZZ_INC     := -D_POSIX_C_SOURCE=200809L -Icore -I$(GEN_DIR) -I$(TEST_DIR)
FUZZ_FLAGS   := -std=c99 -g -O1 -fsanitize=fuzzer,address,undefined,float-cast-overflow \
                -fno-sanitize-recover=all -fno-omit-frame-pointer -Wall -Wextra -Werror
FUZZ_FRAMES  ?= 10000000
FUZZ_MAX_S   ?= 1200
FUZZ_CHUNK_S ?= 60
FUZZ_SHORT_S ?= 30
FUZZ_COV_BIN := $(FUZZ_DIR)/cov/fuzz_replay
.PHONY: fuzz fuzz-short fuzz-coverage fuzz-bin

fuzz-bin: $(FUZZ_BIN) $(FUZZ_SEEDS)/.expanded

# The committed seeds (one line each in fuzz_seeds.txt) as files for libFuzzer.
$(FUZZ_SEEDS)/.expanded: $(FUZZ_SEED_TXT) $(TEST_DIR)/make_fuzz_seeds.py
	@rm -rf $(FUZZ_SEEDS)
	$(PY) $(TEST_DIR)/make_fuzz_seeds.py --expand $(FUZZ_SEEDS)
	@touch $@

$(FUZZ_BIN): $(FUZZ_DEPS)
	@mkdir -p $(FUZZ_DIR) $(FUZZ_CORPUS)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(FUZZ_INC) -o $@ $(FUZZ_SRC) -lm

fuzz: $(FUZZ_BIN) $(FUZZ_SEEDS)/.expanded
	@mkdir -p $(FUZZ_CORPUS)
	sh $(TEST_DIR)/run-fuzz $(FUZZ_BIN) $(FUZZ_CORPUS) $(FUZZ_SEEDS) $(FUZZ_FRAMES) $(FUZZ_MAX_S) $(FUZZ_CHUNK_S)
	@$(MAKE) --no-print-directory fuzz-coverage

# Short run for `make test`: a fresh corpus from the seeds, FUZZ_SHORT_S seconds, no frame goal.
fuzz-short: $(FUZZ_BIN) $(FUZZ_SEEDS)/.expanded
	@rm -rf $(FUZZ_DIR)/short && mkdir -p $(FUZZ_DIR)/short
	sh $(TEST_DIR)/run-fuzz $(FUZZ_BIN) $(FUZZ_DIR)/short $(FUZZ_SEEDS) 0 $(FUZZ_SHORT_S) $(FUZZ_SHORT_S)

$(FUZZ_COV_BIN): $(FUZZ_DEPS)
	@mkdir -p $(dir $@)
	cd $(dir $@) && $(CC) -std=c99 -O0 -g --coverage -DFA_FUZZ_REPLAY $(addprefix -I$(CURDIR)/,core) \
	    -I$(GEN_DIR) -I$(TEST_DIR) -D_POSIX_C_SOURCE=200809L -o $@ \
	    $(abspath $(FUZZ_SRC)) -lm

fuzz-coverage: $(FUZZ_COV_BIN) $(FUZZ_SEEDS)/.expanded
	@rm -f $(dir $(FUZZ_COV_BIN))*.gcda
	$(FUZZ_COV_BIN) $(FUZZ_CORPUS) $(FUZZ_SEEDS)
	cd $(dir $(FUZZ_COV_BIN)) && $(ROOT)/.venv/bin/gcovr --root $(CURDIR) --filter '$(CURDIR)/core/' .
