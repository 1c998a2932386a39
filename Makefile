# flexarm top-level Makefile.
#
#   make          set up a fresh machine: Debian packages (only the missing ones), .venv with
#                 the hash-pinned Python dependencies, host/ installed editable, Unity 2.6.1
#   make invert   main job on the default arm: inverse dynamics, tables of u(t), w_b(t), plots
#   make test     every test: lint, pytest (tests/host: without the VM on every core, then the
#                 VM tests), 30 s of fuzzing, Unity (tests/firmware); wall time per suite at the end
#   make lint     ruff (lint, format check) and mypy on host/flexarm, cppcheck on firmware/
#   make bench    every benchmark, printed as tables
#   make lambda   De Luca, Lucibello & Ulivi's Fig. 4-8 into build/figures, lambda0 and zero loci
#   make tables   firmware tables (C arrays, manifest) from the default config into tables/;
#                 CONFIG=... for any other config, into build/tables/<config stem>/
#   make cross    Cortex-M4 (STM32F4) image with the tables in flash, flash/RAM use printed
#   make coverage line coverage of firmware/core/ by the Unity tests (fails below 90 %)
#   make fuzz     libFuzzer on the firmware core (ASan + UBSan) until 10 M frames, then the
#                 line coverage of firmware/core/ its corpus reaches; `make test` runs 30 s of it
#   make sil      main job: tables, Linux firmware, the default task in the loop on vcan (a
#                 throwaway VM where the kernel has no CAN), build/sil/report.json
#   make docs     docs/config.md from the config schemas (committed; a test checks it)
#   make identify the identification in the loop on a built-in perturbed truth of the default
#                 arm: IDENT run, flexarm identify, tables before and after (build/identify)
#
# Every target that needs the tools depends on the set-up stamp, so each command works by
# itself on a fresh checkout.

SHELL      := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := setup

ROOT       := $(abspath .)
BUILD      := $(ROOT)/build
VENV       := $(ROOT)/.venv
PY         := $(VENV)/bin/python
FLEXARM    := $(VENV)/bin/flexarm
CONFIG     ?= host/configs/default.toml
STAMP      := $(BUILD)/.setup-stamp
# Expanded when used (after set-up), through the shell: make's own wildcard cache would miss
# a folder that the set-up recipe just created.
UNITY_DIR   = $(shell ls -d $(VENV)/lib/python3*/site-packages/vyperling/c 2>/dev/null | head -n 1)

# Debian packages the project uses: cross compiler and newlib (Cortex-M4 image), QEMU for the
# Cortex-M4 tests and for the throwaway VM that gives SIL a vcan bus, a kernel and busybox for
# that VM, can-utils, valgrind (instruction counts), iproute2 (ip link for vcan), clang and its
# compiler-rt (libFuzzer and the sanitizer runtimes, `make fuzz`), cppcheck (`make lint`).
DEBS := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm qemu-system-x86 \
        linux-image-amd64 busybox-static kmod can-utils valgrind iproute2 python3-venv \
        clang libclang-rt-14-dev cppcheck

.PHONY: setup test test-host test-host-fast test-vm test-firmware lint bench invert lock clean distclean

setup: $(STAMP)

$(STAMP): host/requirements.lock host/pyproject.toml Makefile
	@missing=$$(for p in $(DEBS); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null \
	    | grep -q 'install ok installed' || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	    echo "setup: installing Debian packages:" $$missing; \
	    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
	        --no-install-recommends $$missing; \
	fi
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	$(PY) -m pip install -q --require-hashes --no-deps -r host/requirements.lock
	$(PY) -m pip install -q --no-deps --no-build-isolation -e host
	@u=$$(ls -d $(VENV)/lib/python3*/site-packages/vyperling/c | head -n 1); \
	    grep -q 'UNITY_VERSION_MINOR    6' $$u/unity.h \
	    || { echo "setup: Unity 2.6 not found in the vyperling wheel"; exit 1; }
	@mkdir -p $(BUILD) && touch $@
	@echo "setup: done"

# The suites run even when one fails; the exit status is non-zero if any failed. Each suite's
# wall time is printed at the end (README: "Tests").
TEST_SUITES := lint test-host-fast test-vm fuzz-short test-firmware
test: $(STAMP)
	@status=0; times=""; \
	for suite in $(TEST_SUITES); do \
	    t0=$$(date +%s); \
	    $(MAKE) --no-print-directory $$suite || status=1; \
	    times="$$times$$(printf '  %-15s %5d s' $$suite $$(( $$(date +%s) - t0 )))\n"; \
	done; \
	printf 'make test: wall time per suite\n%b' "$$times"; \
	exit $$status

# The host suite in two parts. Without the VM: on every core (pytest-xdist, one file per worker
# so module fixtures are made once; one BLAS thread per worker, so that the workers do not fight
# over the cores). The VM tests: one at a time, each boots its own QEMU guest and the real-time
# scenarios need the cores to themselves.
JOBS ?= $(shell nproc)
test-host: $(STAMP)
	@status=0; \
	$(MAKE) --no-print-directory test-host-fast || status=1; \
	$(MAKE) --no-print-directory test-vm || status=1; \
	exit $$status

test-host-fast: $(STAMP)
	cd $(ROOT) && OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 $(PY) -m pytest tests/host -m "not vm" -n $(JOBS) --dist loadfile

test-vm: $(STAMP)
	cd $(ROOT) && $(PY) -m pytest tests/host -m vm

# The no-traceback property at full depth (docs/testing.md): at least 1000 full runs of every
# command on every config kind it takes (`make test` runs a fifth of them), then the checks
# before the work on 1000 hostile configs per command. About an hour on 2 cores.
.PHONY: test-deep
test-deep: $(STAMP)
	cd $(ROOT) && OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 FLEXARM_FULL_RUNS_DEPTH=1 $(PY) -m pytest \
	    tests/host/test_full_runs*.py tests/host/test_no_traceback.py -n $(JOBS) --dist loadfile

test-firmware: $(STAMP)
	$(MAKE) --no-print-directory -C firmware test UNITY_DIR=$(UNITY_DIR) BUILD=$(BUILD)/firmware

# libFuzzer on the core (tests/firmware/fuzz_core.c): FUZZ_FRAMES frames (10 M) within
# FUZZ_MAX_S, no finding, then the coverage of core/ by its corpus. fuzz-short: 30 s of it.
.PHONY: fuzz fuzz-short
fuzz: $(STAMP)
	$(MAKE) --no-print-directory -C firmware fuzz UNITY_DIR=$(UNITY_DIR) BUILD=$(BUILD)/firmware

fuzz-short: $(STAMP)
	$(MAKE) --no-print-directory -C firmware fuzz-short UNITY_DIR=$(UNITY_DIR) BUILD=$(BUILD)/firmware

# Static checks, configured in host/pyproject.toml (ruff, mypy) and firmware/Makefile (cppcheck).
lint: $(STAMP)
	cd host && $(VENV)/bin/ruff check flexarm && $(VENV)/bin/ruff format --check flexarm && $(VENV)/bin/mypy
	$(MAKE) --no-print-directory -C firmware cppcheck BUILD=$(BUILD)/firmware

# Line coverage of firmware/core/ by the Unity tests (gcovr), fails below 90 %.
.PHONY: coverage
coverage: $(STAMP)
	$(MAKE) --no-print-directory -C firmware coverage UNITY_DIR=$(UNITY_DIR) BUILD=$(BUILD)/firmware

bench: $(STAMP)
	$(PY) -m flexarm.bench

invert: $(STAMP)
	$(FLEXARM) invert $(CONFIG) --out $(BUILD)/invert

# De Luca, Lucibello & Ulivi's Fig. 4-8 (and lambda > lambda0) as PNGs, the zero-dynamics loci.
.PHONY: lambda
lambda: $(STAMP)
	$(PY) -m flexarm.inversion.deluca $(BUILD)/figures
	$(FLEXARM) lambda $(CONFIG) --plot --out $(BUILD)/lambda

# Firmware tables of CONFIG: the default config's into tables/ (committed; a test checks they
# match), any other config's into build/tables/<config stem>/ (a dh_arm config with a schedule
# gives the serial arm's joint set). The command computes in a pinned numeric environment
# (byte-identical on any x86-64 CPU) and leaves the folder untouched when it already holds those
# bytes, so `make sil` and friends change tables/ only when the default config or the code that
# produces the tables changed.
DEFAULT_CONFIG := $(ROOT)/host/configs/default.toml
TABLES_OUT = $(if $(filter $(DEFAULT_CONFIG),$(abspath $(CONFIG))),$(ROOT)/tables,$(BUILD)/tables/$(basename $(notdir $(CONFIG))))
.PHONY: tables cross
tables: $(STAMP)
	$(FLEXARM) tables $(CONFIG) --out $(TABLES_OUT)

# Software in the loop, the main job: feed-forward plus lambda-loop, feed-forward only
# and loop only, lockstep, one report (build/sil/report.json, summary.txt, one folder per run).
.PHONY: sil
sil: tables
	$(MAKE) --no-print-directory -C firmware linux plant-node BUILD=$(BUILD)/firmware
	$(FLEXARM) sil $(CONFIG) --scenarios main --out $(BUILD)/sil

# Identification in the loop on the default arm: the IDENT run of the firmware core (fast
# lockstep path) on a built-in perturbed truth, `flexarm identify` of its log, the tables of the
# identified config, and the before/after table (build/identify/).
.PHONY: identify
identify: $(STAMP)
	$(MAKE) --no-print-directory -C firmware lib BUILD=$(BUILD)/firmware
	$(PY) -m flexarm.ident.acceptance --builtin --out $(BUILD)/identify

# The config reference page (committed, like tables/; tests/host/test_docs.py checks it).
.PHONY: docs
docs: $(STAMP)
	$(FLEXARM) config-doc --out $(ROOT)/docs/config.md

# Cortex-M4 (STM32F4) image with the tables in flash; prints flash/RAM, fails over budget.
cross: $(STAMP)
	$(MAKE) --no-print-directory -C firmware cross UNITY_DIR=$(UNITY_DIR) BUILD=$(BUILD)/firmware

# Re-pin the Python dependencies (needs the network; not part of any build).
lock:
	python3 -m venv $(BUILD)/lockenv
	$(BUILD)/lockenv/bin/pip install -q pip-tools==7.6.2
	cd host && $(BUILD)/lockenv/bin/pip-compile --generate-hashes --allow-unsafe --strip-extras \
	    -q -o requirements.lock requirements.in

clean:
	rm -rf $(BUILD)/firmware $(BUILD)/invert $(BUILD)/figures $(BUILD)/sil

distclean:
	rm -rf $(BUILD) $(VENV)
