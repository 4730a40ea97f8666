# Two entry points for a fresh Debian/Ubuntu machine: `make demo` and `make test`.
# Both build the environment in .venv/ first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test env system-deps clean

# pyalsaaudio compiles against ALSA's headers; install them when missing.
system-deps:
	@tools/install-system-deps

$(STAMP): pyproject.toml | system-deps
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[device,desktop,test]'
	touch $(STAMP)

env: $(STAMP)

demo: env
	$(BIN)/python tools/demo.py --out out/demo

test: env
	$(BIN)/python -m pytest -p no:cacheprovider

clean:
	rm -rf $(VENV) out
