# hqp_dmp: setup, run, test, bench. Everything installs into .venv from PyPI.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SCENARIO ?= config/scenarios/avoid_vortex.yaml
# The ROS message definitions and the ament index live under the venv prefix.
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1
# The controller's matrices are tiny: a threaded OpenBLAS spends milliseconds waking its pool.
export OPENBLAS_NUM_THREADS := 1
# The package's own modules, byte-compiled by setup and aot: with PYTHONDONTWRITEBYTECODE (above)
# no process writes their byte-code, and an editable install has none, so every process would
# compile each module it imports from source (some 0.3 s of a node's start at load,
# bench/results/startup.md). A module changed since is compiled from source until the next
# `make aot` (Python checks each .pyc against its source), never run stale.
PACKAGES := hqp_controller dmp_generator ur10_sim_bridge hqp_dmp_ros hqp_dmp

.PHONY: setup aot run test bench experiments lint clean

setup: $(STAMP)

$(STAMP): requirements.txt requirements-test.txt requirements-ray.txt setup.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip setuptools wheel
	$(PY) -m pip install --quiet -r requirements-test.txt -r requirements-ray.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m pip check
	# Compile the numba kernels once, into the cache a process loads them from when the sources
	# changed since the ahead-of-time build; then the AOT module every other process uses.
	HQP_DMP_NO_AOT=1 $(PY) -c 'import hqp_controller.controller, ur10_sim_bridge.sim'
	$(PY) -m hqp_controller.jit
	$(PY) -m compileall -q $(PACKAGES)
	touch $(STAMP)

# Rebuild the ahead-of-time kernels after a change of hqp_controller/ or ur10_sim_bridge/ (until
# then every process compiles or loads them with numba instead: correct, slower to start).
aot: $(STAMP)
	$(PY) -m hqp_controller.jit
	$(PY) -m compileall -q $(PACKAGES)

run: $(STAMP)
	$(VENV)/bin/hqp-dmp run $(SCENARIO)

test: $(STAMP)
	$(PY) -m pytest test

bench: $(STAMP)
	$(PY) -m pip install --quiet -r bench/requirements.txt
	$(PY) bench/solver.py
	$(PY) bench/tick.py
	$(PY) bench/tick.py --load
	$(PY) bench/tick.py --load --ellipsoids
	$(PY) bench/fuzz_ticks.py
	$(PY) bench/dmp.py
	$(PY) bench/sim.py
	$(PY) bench/graph_realtime.py
	$(PY) bench/lockstep.py

experiments: $(STAMP)
	$(VENV)/bin/hqp-dmp experiments

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache hqp_controller/_aot_kernels*.so hqp_controller/_aot_kernels.json
