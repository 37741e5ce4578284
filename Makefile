# One command each: set up, run, test, lint, benchmark. `make help` lists them.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PACKAGES := anat_description anat_ros_util anat_trajectory anat_hw_bridge anat_control \
	anat_viz anat_bringup anat_experiment anat_bench
OUT ?= out

.PHONY: help setup run offline test test-starved lint bench urdf params docs clean toolchain \
	firmware

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-12s %s\n", $$1, $$2}'

setup: $(VENV)/.installed  ## create .venv and install the pinned requirements and the packages

# tf2_msgs and control_msgs are not on the package index: generated into the venv from
# third_party/ where they do not import (third_party/README.md).
$(VENV)/.installed: requirements.txt $(foreach p,$(PACKAGES),$(p)/setup.py) third_party/build.py \
		$(wildcard third_party/*/package.xml)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) third_party/build.py
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
		--config-settings editable_mode=compat $(foreach p,$(PACKAGES),-e ./$(p))
	touch $@

run: setup  ## the simulated rectangle experiment: four ROS 2 nodes, lockstep, 2 laps
	$(VENV)/bin/anat_experiment --laps 2 --mode lockstep --out $(OUT)

offline: setup  ## the same experiment without ROS (cores only), 2 laps
	$(VENV)/bin/anat_offline_sim --laps 2 --json $(OUT)/offline_metrics.json

# One pytest worker per core (pytest-xdist); the tests that share a module fixture
# (a colcon install, a recorded run) stay on one worker (xdist_group).
PYTEST := $(PY) -m pytest -n auto --dist loadgroup

test: setup firmware  ## the whole test suite (the firmware's tests run it under simavr)
	$(PYTEST)

test-starved: setup firmware  ## the suite with two busy processes beside it (docs/testing.md)
	@bash -c 'while :; do :; done' & h1=$$!; bash -c 'while :; do :; done' & h2=$$!; \
	trap 'kill $$h1 $$h2' EXIT; $(PYTEST)

# The AVR toolchain and simavr (Debian packages; installed with apt-get as root, or sudo).
AVR_PACKAGES := gcc-avr avr-libc binutils-avr libsimavr-dev
toolchain:  ## install gcc-avr, avr-libc and libsimavr-dev if missing (Debian, root or sudo)
	@if command -v avr-gcc >/dev/null && [ -f /usr/include/simavr/sim_avr.h ] \
		&& [ -f /usr/lib/avr/include/avr/io.h ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ]; then SUDO=; elif command -v sudo >/dev/null; then SUDO=sudo; \
	else echo "make toolchain: need root or sudo to apt-get install $(AVR_PACKAGES)" >&2; exit 1; fi; \
	command -v apt-get >/dev/null || { echo "make toolchain: no apt-get here: install $(AVR_PACKAGES) by hand" >&2; exit 1; }; \
	$$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $(AVR_PACKAGES) >/dev/null

firmware: toolchain  ## build the ATmega16 firmwares and the simavr harness into firmware/build
	$(MAKE) -C firmware

lint: setup  ## ruff and mypy
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

bench: setup  ## the benchmark (a few minutes): cores, middleware, the real-time loop; bench/results.md
	$(VENV)/bin/anat_benchmark --out bench

urdf: setup  ## regenerate the shipped URDF from anat_description/parameters.py
	$(VENV)/bin/anat_urdf

params: setup  ## regenerate the nodes' config YAMLs and README tables from their specs
	$(PY) -m anat_bringup.param_docs

docs: params  ## the above, the package picture (docs/packages.svg), README's benchmark table
	$(PY) -m anat_bringup.package_map
	$(PY) -m anat_bench.readme_table

clean:  ## remove the venv, colcon folders, run outputs and the firmware build
	rm -rf $(VENV) build install log $(OUT) firmware/build
