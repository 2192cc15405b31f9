# All set-up happens here: `make run` and `make test` work on a fresh clone.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: run test docs bench gap-bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# torch first and pinned: the CPU build on this disk, never a CUDA one.
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/gearpipe run

test: $(STAMP)
	$(BIN)/python -m pytest -q

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

# The API reference in docs/_build/html; warnings are errors. It executes the notebook (about a minute).
docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

bench: $(STAMP)
	$(BIN)/python benchmarks/simulate.py
	$(BIN)/python benchmarks/features.py
	$(BIN)/python benchmarks/gfd_baseline.py
	$(BIN)/python benchmarks/gfd_cross_load.py
	$(BIN)/python benchmarks/gfd_gap.py
	$(BIN)/python benchmarks/new_conditions.py --no-progress
	$(BIN)/python benchmarks/one_recording_per_class.py

gap-bench: $(STAMP)
	$(BIN)/gearpipe gap benchmark --jobs 2

clean:
	rm -rf $(VENV) runs output docs/_build docs/jupyter_execute docs/cli.rst
