# Two commands for a fresh machine with Python 3.11: `make demo` and `make test`.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test benchmark clean

$(STAMP): setup.cfg pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# The CPU build of torch first: an unpinned torch would pull a CUDA build of several GB.
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev,ray,bullet]'
	touch $(STAMP)

install: $(STAMP)

demo: install
	$(BIN)/python -m benchmarks run interference --out results/interference

test: install
	$(BIN)/python -m pytest -q

benchmark: install
	$(BIN)/python -m benchmarks list

clean:
	rm -rf $(VENV) build *.egg-info
