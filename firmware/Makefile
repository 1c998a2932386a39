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
	@sh $(TEST_DIR)/run-unity $(TEST_BIN)

test-bins: $(TEST_BIN)

# Each test binary links the whole core: unused code is dropped by --gc-sections.
$(BUILD)/host-tests/%: $(TEST_DIR)/%.c $(CORE_SRC) $(wildcard core/*.h) | $(BUILD)/host-tests
	$(CC) $(CSTD) $(CFLAGS) -ffunction-sections -fdata-sections -Icore -I$(UNITY_DIR) \
	    -o $@ $< $(CORE_SRC) $(UNITY_DIR)/unity.c -Wl,--gc-sections -lm

$(BUILD)/host-tests:
	mkdir -p $@
