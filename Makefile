# Two entry points for a fresh clone: `make report` and `make test`.
# Both create .venv on first use and are idempotent afterwards; `make report` also
# rewrites the claims table between README.md's claims markers.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
REPORT ?= report

.PHONY: setup setup-test test report clean

setup: $(VENV)/.setup-stamp

setup-test: $(VENV)/.setup-test-stamp

$(VENV)/.setup-stamp: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.setup-test-stamp: $(VENV)/.setup-stamp
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

test: setup-test
	$(BIN)/python -m pytest -n 2 --dist loadgroup -q --durations=15

report: setup
	$(BIN)/pvcell report --out $(REPORT) --readme README.md

clean:
	rm -rf $(VENV) $(REPORT) .pvcell-cache .pytest_cache .hypothesis
