# xview — every target sets itself up on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install lint format test test-all bench bench-generate bench-train bench-precision bench-geoloc bench-vo demo results results-run data-demo data-cpu clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt torch==2.13.0
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

# ruff (pyproject.toml's [tool.ruff]): the checks CI runs, and the formatter that fixes what it can
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# two pytest-xdist workers, each test file on one of them (its module fixtures built once); TEST_WORKERS=0: one process
TEST_WORKERS ?= 2
test: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-all: $(STAMP)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m ''

demo: $(STAMP)
	$(PY) -m xview.results.demo

bench: bench-generate bench-train bench-precision bench-geoloc bench-vo

bench-generate: $(STAMP)
	$(PY) benchmarks/bench_generate.py

bench-train: $(STAMP)
	$(PY) benchmarks/bench_train.py

bench-precision: $(STAMP)
	$(PY) benchmarks/bench_precision.py

bench-geoloc: $(STAMP)
	$(PY) benchmarks/bench_geoloc.py

bench-vo: $(STAMP)
	$(PY) benchmarks/bench_vo.py

# docs/RESULTS.md from the runs under outputs/results/, or their figures kept in docs/results/record/
# (results-run makes them on the record's dataset: about 8 h on 2 cores, resumable, the flights two at a time;
#  `python -m xview.results run --only <step> ...` reruns some)
results: $(STAMP)
	$(PY) -m xview.results

results-run: $(STAMP)
	$(PY) -m xview.results run --jobs 2

data-demo: $(STAMP)
	$(PY) -m xview.sim.generate dataset=demo

data-cpu: $(STAMP)
	$(PY) -m xview.sim.generate dataset=cpu

clean:
	rm -rf $(VENV) .pytest_cache
