# The two commands of the quick start: `make run` and `make test`.
# Both create .venv from the pinned requirements when it is missing (and only
# then), install the package into it, then run or test. `make test-fast` runs
# the quick part of the suite while working: the numerical core and the single
# nodes (test/core, test/nodes), under 90 s.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast report bench clean

$(STAMP): requirements.txt constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -r requirements.txt -c constraints.txt
	touch $(STAMP)

# The package is installed as a user would install it (console scripts in
# bin/, data files in share/), again whenever a source or config file changes.
SOURCES := $(shell find quad_ros config resource -type f -not -name '*.pyc') setup.py setup.cfg package.xml
$(VENV)/.package: $(STAMP) $(SOURCES)
	$(BIN)/pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation --force-reinstall .
	rm -rf build quad_ros.egg-info
	touch $@

run: $(VENV)/.package
	$(BIN)/quad-ros run mission_noisy

# The whole suite (test/: core, nodes, graph, tools, packaging), as CI runs it:
# TEST_WORKERS processes, each taking whole modules (their fixtures are made
# once, and a module's graphs keep its ROS domain); TEST_WORKERS=0 runs it in
# this process alone.
TEST_WORKERS ?= 2
test: $(VENV)/.package
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-fast: $(VENV)/.package
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m "core or nodes" test/core test/nodes

report: $(VENV)/.package
	$(BIN)/quad-ros report --out docs/report

bench: $(VENV)/.package
	$(BIN)/quad-ros bench --json bench.json

clean:
	rm -rf $(VENV) build *.egg-info runs
