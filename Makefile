# Spool: every command installs what it needs (see README).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
SPOOL := $(VENV)/bin/spool
CARGO ?= cargo

.PHONY: setup fmus test test-rust test-python demo bench lint memcheck clean deps

# libclang for bindgen: installed with apt when run as root, otherwise named.
deps:
	@if ! ldconfig -p 2>/dev/null | grep -q 'libclang\(-[0-9.]*\)\?\.so'; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing libclang-dev (bindgen needs libclang)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libclang-dev >/dev/null; \
	  else \
	    echo "bindgen needs libclang: run 'sudo apt-get install libclang-dev' (Debian package libclang-dev)"; exit 1; \
	  fi; \
	fi

$(VENV)/.installed: requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q -r requirements.txt
	$(VENV)/bin/pip install -q -e .
	touch $@

setup: $(VENV)/.installed

fmus: deps
	$(CARGO) run -q -p xtask -- fmus

lint: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy -q --workspace --all-targets -- -D warnings

test-rust: deps
	$(CARGO) test -q --workspace

test-python: fmus setup
	$(VENV)/bin/pytest -q tests

test: test-rust test-python

demo: fmus setup
	$(SPOOL) demo --out out

bench: fmus setup
	$(CARGO) bench -q -p fmu-engine --bench step_alloc
	$(CARGO) bench -q -p fmu-driveline --bench step_alloc
	$(PY) -m spool.bench

memcheck: deps
	bash tests-c/memcheck.sh

clean:
	rm -rf dist out target
