# Two commands on a fresh machine with Python 3.11:  make demo  and  make test
PY     ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# the default scene and the resolution that finishes in about 10 minutes on 2 cores
DEMO_SCENE ?= dam-break-obstacle
DEMO_HDX   ?= 20
DEMO_OUT   ?= results/demo

.PHONY: demo test test-fast book bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test,book]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/sph run $(DEMO_SCENE) --H-dx $(DEMO_HDX) --backend fast --out $(DEMO_OUT)
	@echo "figures: $(DEMO_OUT)/*.png"

test: $(STAMP)
	$(BIN)/python -m pytest -q

book: $(STAMP)
	$(BIN)/python book/build.py --full

bench: $(STAMP)
	$(BIN)/sph bench

clean:
	rm -rf results book/_build .pytest_cache .hypothesis
