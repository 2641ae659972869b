# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# pyisomme and objective-rating-metrics, the peers the CFC filters, injury criteria and ISO/TS
# 18571 ratings are tested against, in an environment of their own (requirements-peer.txt)
PEER := .venv-peer
PEER_STAMP := $(PEER)/.installed
# what the plugin library is built from (plugins/<kind>/ and register.c; not plugins/tests/)
PLUGIN_SOURCES := $(filter-out plugins/tests/%,$(wildcard plugins/*.c plugins/*/*.[ch]))

.PHONY: demo test ctest install peer clean models

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml $(wildcard setup.py) $(PLUGIN_SOURCES)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@touch $(STAMP)

$(PEER_STAMP): requirements-peer.txt
	$(PYTHON) -m venv $(PEER)
	$(PEER)/bin/python -m pip install --quiet --disable-pip-version-check -r requirements-peer.txt
	@touch $(PEER_STAMP)

install: $(STAMP)

peer: $(PEER_STAMP)

demo: $(STAMP)
	$(BIN)/vom demo

# the whole suite; it includes the plugins' C-level tests (tests/test_ctests.py compiles and runs
# plugins/tests/test_plugins.c with the system cc against the mujoco wheel). Two worker processes
# (pytest-xdist), a test file to a worker (module fixtures are computed once): 5.8 min on this
# 2-core machine, against 10.1 min in one process (`.venv/bin/python -m pytest -q` still works).
test: $(STAMP) $(PEER_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

# the plugins' C-level tests alone
ctest: $(STAMP) $(PEER_STAMP)
	$(BIN)/python -m pytest -q tests/test_ctests.py

models: $(STAMP)
	$(BIN)/python scripts/generate_models.py

clean:
	rm -rf $(VENV) $(PEER) build *.egg-info
