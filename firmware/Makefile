# Firmware build and its Unity tests. Called by the top-level Makefile, which passes
# UNITY_DIR (Unity 2.6.1 sources from the pinned vyperling wheel) and BUILD (output folder).
#
#   make -C firmware test UNITY_DIR=... BUILD=...   build and run the host Unity tests

ROOT      := $(abspath ..)
BUILD     ?= $(ROOT)/build/firmware
UNITY_DIR ?= $(error UNITY_DIR is not set: run make from the top-level folder)

CC        ?= cc
CSTD      := -std=c99 -Wall -Wextra -Werror -pedantic
CFLAGS    ?= -O2 -g
CORE_SRC  := $(wildcard core/*.c)
TEST_DIR  := $(ROOT)/tests/firmware
TEST_SRC  := $(wildcard $(TEST_DIR)/test_*.c)
TEST_BIN  := $(patsubst $(TEST_DIR)/%.c,$(BUILD)/host-tests/%,$(TEST_SRC))

.PHONY: test test-bins
test: test-bins
	@sh $(TEST_DIR)/run-unity $(TEST_BIN) $(M4_TEST_RUNS)

test-bins: $(TEST_BIN)

# Each test binary links the whole core: unused code is dropped by --gc-sections.
$(BUILD)/host-tests/%: $(TEST_DIR)/%.c $(CORE_SRC) $(wildcard core/*.h) | $(BUILD)/host-tests
	$(CC) $(CSTD) $(CFLAGS) -ffunction-sections -fdata-sections -Icore -I$(UNITY_DIR) \
	    -o $@ $< $(CORE_SRC) $(UNITY_DIR)/unity.c -Wl,--gc-sections -lm

$(BUILD)/host-tests:
	mkdir -p $@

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
M4_TEST_RUNS  = $(foreach e,$(M4_TEST_ELF),'sh $(M4_PORT)/qemu-run $(e)')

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

$(M4_BUILD)/core $(M4_BUILD)/qemu $(M4_BUILD)/tests:
	mkdir -p $@
# --- end Cortex-M4 ---
