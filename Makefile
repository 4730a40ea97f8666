# Two entry points for a fresh Debian/Ubuntu machine: `make demo` and `make test`.
# Both build the environment in .venv/ first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-floors env system-deps clean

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

# The declared dependency floors (pyproject.toml), installed exactly, run the suite: a floor
# below what the code needs fails here rather than on a user's machine. CI runs it after
# `make test`.
FLOORS := .venv-floors
test-floors: system-deps
	$(PY) -m venv $(FLOORS)
	$(FLOORS)/bin/pip install -q --upgrade pip
	$(PY) tools/floors.py > $(FLOORS)/floors.txt
	$(FLOORS)/bin/pip install -q -c $(FLOORS)/floors.txt -e '.[device,desktop,test]'
	$(FLOORS)/bin/python tools/floors.py --check
	$(FLOORS)/bin/python -m pytest -p no:cacheprovider

clean:
	rm -rf $(VENV) $(FLOORS) out
