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
	$(MAKE) --no-print-directory test-blender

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
	rm -rf $(VENV) $(FLOORS) $(BVENV) out

# The Blender add-on (blender/linein_mocap, docs/BLENDER.md): its zip, and its tests with Blender
# as a Python module in a venv of its own (bpy 5.0.1 is built for Python 3.11 and needs numpy<2,
# which the main venv does not pin); they call the main venv's mocap.
BPY ?= python3.11
BVENV := .venv-blender
BSTAMP := $(BVENV)/.installed
ADDON_ZIP := out/linein_mocap.zip

.PHONY: blender-addon blender-env test-blender

$(ADDON_ZIP): $(wildcard blender/linein_mocap/*)
	@mkdir -p out
	$(PY) tools/build_blender_addon.py blender/linein_mocap $@

blender-addon: $(ADDON_ZIP)

$(BSTAMP):
	$(BPY) -m venv $(BVENV)
	$(BVENV)/bin/pip install -q --upgrade pip
	$(BVENV)/bin/pip install -q 'bpy==5.0.1' 'numpy<2' pytest
	touch $(BSTAMP)

blender-env: $(BSTAMP)

test-blender: env blender-env blender-addon
	LINEIN_MOCAP=$(CURDIR)/$(BIN)/mocap $(BVENV)/bin/python -m pytest -p no:cacheprovider tests/blender
