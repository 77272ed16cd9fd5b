# One entry point for users and CI. `make demo` and `make test` set everything up first.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
SOURCES := $(shell find adept_common adept_sim adept_nac assembly_supervisor assembly_records \
             assembly_rigs config urdf scripts resource \
             -type f ! -name '*.pyc') setup.py setup.cfg package.xml
# The venv is the ament prefix: `ros2 run` and ament_index find the package there.
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: venv install demo test test-fast bench lint clean

venv: $(VENV)/.stamp-deps

$(VENV)/.stamp-deps: requirements.txt requirements-dev.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -c 'import sys; assert sys.version_info[:2] == (3, 11), sys.version'
	$(BIN)/pip install -q --upgrade 'pip==25.3' 'setuptools==80.9.0' 'wheel==0.45.1'
	$(BIN)/pip install -q -r requirements.txt -r requirements-dev.txt
	touch $@

# A regular (non-editable) install: it is the one that installs data_files (share/, lib/).
install: $(VENV)/.stamp-install

$(VENV)/.stamp-install: $(VENV)/.stamp-deps $(SOURCES)
	$(BIN)/pip install -q --no-deps --no-build-isolation --force-reinstall .
	rm -rf build *.egg-info
	touch $@

# The main job: the six-layer peg-in-hole of seed 0 with the improved strategy (the thesis
# strategy's rectangular searches take minutes of sim time on the thesis' hole placement).
demo: install
	$(BIN)/demo --set strategy=improved

# The unit and closed-loop layers on both cores, then the graph layer alone (its lockstep
# processes need the machine); both always run, and either failing fails the target.
test: install
	$(BIN)/python -m pytest -q -n 2 -m 'not graph' test; unit=$$?; \
	$(BIN)/python -m pytest -q -m graph test; graph=$$?; \
	test $$unit -eq 0 -a $$graph -eq 0

# The unit layer only (pure cores, in-process nodes): under a minute.
test-fast: install
	$(BIN)/python -m pytest -q -m unit test

bench: install
	$(BIN)/python bench/lockstep.py
	$(BIN)/python bench/contact_physics.py
	$(BIN)/python bench/nac_claims.py
	$(BIN)/python bench/peg_in_hole.py
	$(BIN)/python bench/recorder.py
	$(BIN)/python bench/thesis_tables.py
	$(BIN)/python bench/maze_verdicts.py
	$(BIN)/python bench/identify.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
