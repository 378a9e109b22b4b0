# Two entry points for a fresh machine with Python 3.11:
#   make demo   set up .venv and plan the default world into out/default
#   make test   set up .venv and run the whole test suite
# and for development:
#   make test-fast  the tests not marked slow, drake or notebook (pyproject.toml, tests/conftest.py)
#   make lint       ruff and mypy as configured in pyproject.toml (CI runs it after make test)
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast lint bench setup clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -r requirements.txt
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
# compile every planner's numba kernels into their on-disk cache once (2 min on the loaded 2-core machine)
	$(BIN)/python -m semcov.bench warm
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m semcov.run worlds/default.yaml --out out/default

# whole test files per worker, two workers: the module-level caches of a file stay in one process;
# files in the order tests/conftest.py gives them (the longest first), not by their number of tests
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not drake and not notebook"

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python -m semcov.bench core

clean:
	rm -rf $(VENV) out .mypy_cache .ruff_cache

# Opt-in: prove the ultralytics YOLO segmenter adapter in its own virtualenv (several GB: ultralytics
# pulls torch 2.14.1 + torchvision 0.29.1). Runs offline: one short epoch on rendered data, then
# segments a held-out render through semcov.perception.yolo into a grid. Not part of `make test`.
YOLO_VENV := .venv-yolo
YOLO_CFG := out/yolo/config
.PHONY: test-yolo
$(YOLO_VENV)/.installed: requirements.txt requirements-yolo.txt pyproject.toml
	$(PYTHON) -m venv $(YOLO_VENV)
	grep -v -i '^torch==' requirements.txt > $(YOLO_VENV)/base-requirements.txt
	$(YOLO_VENV)/bin/python -m pip install -q -r requirements-yolo.txt -r $(YOLO_VENV)/base-requirements.txt
	$(YOLO_VENV)/bin/python -m pip install -q --no-deps --no-build-isolation -e .
	touch $@

test-yolo: $(YOLO_VENV)/.installed
	mkdir -p $(YOLO_CFG)/Ultralytics
	cp "$$($(YOLO_VENV)/bin/python -c 'import matplotlib, pathlib; print(pathlib.Path(matplotlib.get_data_path(), "fonts/ttf/DejaVuSans.ttf"))')" $(YOLO_CFG)/Ultralytics/Arial.ttf
	YOLO_OFFLINE=1 YOLO_AUTOINSTALL=0 YOLO_CONFIG_DIR=$(CURDIR)/$(YOLO_CFG) nice -n 19 $(YOLO_VENV)/bin/python -m semcov.perception.yolo selftest --out out/yolo
