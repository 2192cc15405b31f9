# All set-up happens here: `make run` and `make test` work on a fresh clone.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: run test floors docs bench gap-bench clean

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

# make floors: the declared lowest versions installed and tested, in a venv of their own. Every ">="
# dependency is pinned to its floor (.ci/floor_constraints.py reads pyproject.toml); what the floors
# pull in themselves, and the test extra (tools, which no user of gearpipe installs), stay free.
FLOORS := .venv-floors
FLOORS_STAMP := $(FLOORS)/.installed
# A subset that uses every dependency: io (h5py, pyarrow, pandas, scipy.io), decompose (EMD-signal,
# numba, PyWavelets), features (tqdm, processes), models (torch, scikit-learn), evaluate (grouped
# folds), transfer (matplotlib), order (scipy.signal), tracking and the learning commands (mlflow,
# its SQLite store and server), the gap benchmark on a dask cluster, a seeded gap calibration
# (scipy.stats.qmc, sklearn's Gaussian process).
FLOORS_TESTS := tests/test_packaging.py tests/io tests/decompose/test_decompose_numba.py \
	tests/decompose/test_decompose_api.py tests/features/test_features_extract.py \
	tests/features/test_features_cli.py tests/models tests/evaluate/test_evaluate_protocols.py \
	tests/transfer/test_transfer_curve.py tests/order tests/tracking tests/cli/test_cli_learn.py \
	tests/gap/test_gap_benchmark_dask.py tests/gap/test_gap_inmodel.py::test_calibration_recovers_a_hidden_tip_relief

$(FLOORS_STAMP): pyproject.toml .ci/floor_constraints.py
	rm -rf $(FLOORS)
	$(PY) -m venv $(FLOORS)
	$(FLOORS)/bin/python -m pip install --quiet --upgrade pip
	$(FLOORS)/bin/python -m pip install --quiet torch==2.13.0
	$(FLOORS)/bin/python .ci/floor_constraints.py > $(FLOORS)/constraints.txt
	$(FLOORS)/bin/python -m pip install --quiet -c $(FLOORS)/constraints.txt -e '.[test]'
	touch $(FLOORS_STAMP)

# numba's cache of its own (numba at its floor would otherwise recompile over .venv's kernels)
floors: $(FLOORS_STAMP)
	NUMBA_CACHE_DIR=$(CURDIR)/$(FLOORS)/numba-cache $(FLOORS)/bin/python -m pytest -q -p no:cacheprovider --durations=10 $(FLOORS_TESTS)

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[docs]'
	touch $(DOCS_STAMP)

# The API reference in docs/_build/html; warnings are errors. It executes the notebook (about a minute).
docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

bench: $(STAMP)
	$(BIN)/python benchmarks/simulate.py
	$(BIN)/python benchmarks/features.py
	$(BIN)/python benchmarks/order_track.py
	$(BIN)/python benchmarks/gfd_baseline.py
	$(BIN)/python benchmarks/gfd_cross_load.py
	$(BIN)/python benchmarks/gfd_gap.py
	$(BIN)/python benchmarks/new_conditions.py --no-progress
	$(BIN)/python benchmarks/one_recording_per_class.py

gap-bench: $(STAMP)
	$(BIN)/gearpipe gap benchmark --jobs 2

clean:
	rm -rf $(VENV) $(FLOORS) runs output docs/_build docs/jupyter_execute docs/cli.rst
