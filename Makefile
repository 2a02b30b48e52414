# falco-fsw: the two commands a newcomer needs are `make sim` and `make test`.
# Both set up what they need (a virtual environment in .venv, and on Debian the
# firmware toolchain) and then run.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
FALCO  := $(VENV)/bin/falco
DEBIAN_PACKAGES := clang lld llvm msp430mcu libclang-rt-14-dev
SIM_OUT ?= sim-out

.PHONY: sim test bench firmware deps venv clean help

help:
	@echo "make sim     set up and fly FALCO-4 in simulation (report and plots in $(SIM_OUT)/)"
	@echo "make test    set up and run the whole test suite"
	@echo "make bench   run the benchmarks (benchmarks/results.json)"
	@echo "make firmware  cross-build the MSP430 image"

$(VENV)/.installed-%: pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
	  { echo "falco-fsw needs Python >= 3.11 (found $$($(PYTHON) --version))"; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || \
	  { echo "python venv failed: on Debian, apt-get install python3-venv"; exit 1; }
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[$*]'
	@touch $@

venv: $(VENV)/.installed-test

# The Debian packages for the firmware: installed when missing and we may (root or sudo).
deps:
	@missing=""; for p in $(DEBIAN_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; elif sudo -n true 2>/dev/null; then SUDO="sudo -n"; \
	  else echo "missing Debian packages:$$missing (run: sudo apt-get install$$missing)"; exit 1; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi

sim: $(VENV)/.installed-plot
	$(FALCO) sim --scenario paper-flight --out $(SIM_OUT)

test: deps $(VENV)/.installed-test
	$(MAKE) -C firmware/msp430 all host test
	$(VENV)/bin/mypy falco_fsw/gnc falco_fsw/flight falco_fsw/app
	$(PY) -m pytest -q

bench: deps $(VENV)/.installed-test
	$(MAKE) -C firmware/msp430 all host
	$(PY) benchmarks/run.py

firmware: deps
	$(MAKE) -C firmware/msp430 all

clean:
	rm -rf $(VENV) $(SIM_OUT) build *.egg-info
	$(MAKE) -C firmware/msp430 clean
