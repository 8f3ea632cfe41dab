# Two commands for a fresh machine with Python 3.11: `make demo` and `make test`.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.docs-installed

.PHONY: install demo test lint format docs benchmark figures clean

$(STAMP): setup.cfg pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# The CPU build of torch first: an unpinned torch would pull a CUDA build of several GB.
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev,ray,bullet]'
	touch $(STAMP)

install: $(STAMP)

demo: install
	$(BIN)/python -m benchmarks run interference --out runs/interference

test: install
	$(BIN)/python -m pytest -q

# The formatter (120 columns, ruff.toml) and pyflakes' checks; `make format` rewrites in place.
lint: install
	$(BIN)/ruff format --check --diff .
	$(BIN)/ruff check .

format: install
	$(BIN)/ruff format .

$(DOCS_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

# The documentation site into site/, warnings as errors, then every internal link and image checked.
docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict
	$(BIN)/python docs/scripts/check_links.py site

benchmark: install
	$(BIN)/python -m benchmarks list

# Redraw the committed figures under results/ from their run folders (nothing is trained). The runs of
# results/ant, ant-probe, gmm (Ant), novelty and interference kept no per-sample BCs: not redrawable.
figures: install
	$(BIN)/python -m benchmarks run cheetah --figures-only --out results/cheetah
	$(BIN)/python -m benchmarks run cheetah --figures-only --out results/cheetah-maxvar-100
	$(BIN)/python -m benchmarks run cheetah --figures-only --out results/cheetah-l2-0.005
	$(BIN)/python -m benchmarks run cheetah --figures-only --out results/cheetah-l2-0.05
	$(BIN)/python -m benchmarks run ant --figures-only --out results/ant-fig2
	$(BIN)/python -m benchmarks run ant --figures-only --out results/ant-fig2-60
	$(BIN)/python -m benchmarks run ant --figures-only --out results/ant-fast
	$(BIN)/python -m benchmarks run adaptation --domain cheetah --figures-only --out results/adaptation-cheetah
	$(BIN)/python -m benchmarks run adaptation --domain cheetah --strategies maxvar --figures-only \
		--pretrained results/cheetah-maxvar-100 --out results/adaptation-cheetah-maxvar100
	$(BIN)/python -m benchmarks run adaptation --domain ant --figures-only --out results/adaptation
	$(BIN)/python -m benchmarks run gmm --domain cheetah --figures-only --out results/gmm-cheetah
	# Issue 27's experiments (results/RESULTS.md, "Why the forward side falls short").
	for run in backward-ceiling like-for-like deterministic-resets no-position horizon-330 rank authors-setting \
		population-100 population-400 population-1000; do \
		$(BIN)/python -m benchmarks run cheetah --figures-only --out results/why-forward/$$run || exit 1; done
	$(BIN)/python -m benchmarks run symmetry --figures-only --out results/why-forward/symmetry
	$(BIN)/python -m benchmarks run ant --figures-only --out results/why-forward/ant-unbounded-trained
	$(BIN)/python -m benchmarks run ant --figures-only --out results/why-forward/ant-bullet
	$(BIN)/python -m benchmarks run paper-simulator --figures-only --out results/why-forward/bullet-cheetah
	$(BIN)/python -m benchmarks run why-forward

clean:
	rm -rf $(VENV) build site *.egg-info
