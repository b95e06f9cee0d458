# APF robot stack. `make demo` runs the simulated mission; `make test` runs every test.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
VENV := $(or $(APF_VENV),.venv)
STAMP := $(VENV)/.apf-installed
WORLD ?=
METHOD ?=
VIEW ?=

.PHONY: all build test demo bench lint lock clean firmware browser
all: build

$(STAMP): requirements.lock requirements-robot.txt tools/setup_venv.sh tools/fix_ros_wheels.sh
	tools/setup_venv.sh

## build: create .venv (first time) and colcon build the workspace
build: $(STAMP)
	tools/colcon_build.sh

## firmware: the microcontroller firmware for Uno + Mega 2560 (flash/RAM use printed, fails when
## over a chip's limits) and its simavr runner; installs gcc-avr, avr-libc, simavr if missing
firmware:
	tools/ensure_avr_toolchain.sh --compiler
	$(MAKE) -s -C src/apf_base_driver/firmware all
	@if tools/ensure_avr_toolchain.sh; then $(MAKE) -s -C src/apf_base_driver/firmware sim; \
	  else echo "warning: simavr could not be installed: the firmware simulator test will skip" >&2; fi

## browser: Debian's chromium for the live page's browser tests (apt-get when root and missing)
browser:
	@tools/ensure_chromium.sh >/dev/null || echo "warning: chromium could not be installed: make test will fail the browser tests" >&2

## test: build, then lint, type-check, colcon test of all packages, integration tests in test/
test: build firmware browser
	tools/run_tests.sh

## demo: the simulated mission (WORLD=... METHOD=... to choose; VIEW=1: watch it live)
demo: build
	WORLD='$(WORLD)' METHOD='$(METHOD)' VIEW='$(VIEW)' tools/demo.sh

## bench: the stack's benchmark table
bench: build
	tools/bench.sh

lint: build
	tools/run_tests.sh --lint-only

## lock: re-resolve requirements.txt into requirements.lock
lock:
	rm -rf /tmp/apf-lock-venv && python3 -m venv /tmp/apf-lock-venv
	/tmp/apf-lock-venv/bin/pip install -q -r requirements.txt
	/tmp/apf-lock-venv/bin/python tools/make_lock.py /tmp/apf-lock-venv > requirements.lock

clean:
	rm -rf build install log artifacts src/apf_base_driver/firmware/build
