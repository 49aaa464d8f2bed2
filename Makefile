# Workspace commands. `make help` lists them.
#
# Every recipe that needs Python or ROS runs through scripts/with-env.sh: ROS
# (system /opt/ros/jazzy or the PyPI .venv), the colcon overlay install/, DDS
# discovery on this host only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and
# ROS_DOMAIN_ID (default 57; set it to run several things side by side).
#
# run, sim, test and bench first check that setup is current: the stamp that
# scripts/setup.sh leaves must be newer than requirements/lock.txt and every
# build input under src/ (scripts/build_inputs.sh; Python modules of the ament_python
# packages are symlinked, so editing them needs no rebuild).

SHELL := /bin/bash
.DEFAULT_GOAL := help

CONTROLLER ?=
TRAJECTORY ?= sine
DURATION ?= 10
PRESET ?= bench
OUT ?= results/sim
MODE ?=
PLANT ?= sim
RUNS ?= runs

WITH_ENV := scripts/with-env.sh
VENV_STAMP := .venv/.lock-stamp
SETUP_STAMP := install/.elhs-colcon-stamp
BUILD_INPUTS := $(shell scripts/build_inputs.sh)
SIM_ARGS = $(if $(CONTROLLER),--controller $(CONTROLLER)) --trajectory $(TRAJECTORY) --duration $(DURATION) \
	--preset $(PRESET) --out $(OUT) $(if $(PARAMS),--params $(PARAMS))
RUN_ARGS = $(if $(CONTROLLER),--controller $(CONTROLLER)) --trajectory $(TRAJECTORY) --duration $(DURATION) \
	--preset $(PRESET) $(if $(MODE),--mode $(MODE)) --out $(RUNS) $(if $(COMPOSE),--compose $(COMPOSE)) \
	--plant $(PLANT) $(if $(RIG),--rig $(RIG)) $(if $(ARM),--arm $(ARM)) \
	$(if $(PARAMS),--params $(PARAMS)) $(if $(GAINS),--gains $(GAINS))

.PHONY: help setup run sim test lint bench profile tune compare analyze commission lock clean distclean

help:
	@echo "make setup   create/refresh .venv and build src/ with colcon (idempotent)"
	@echo "make sim     offline closed-loop simulation (CONTROLLER=gismc_ppc, pid on the excitation,"
	@echo "             TRAJECTORY=$(TRAJECTORY) DURATION=$(DURATION) PRESET=$(PRESET) OUT=$(OUT))"
	@echo "make run     the ROS node suite, one run recorded to MCAP (CONTROLLER as for sim,"
	@echo "             TRAJECTORY, DURATION, PRESET, MODE=lockstep|realtime (default: lockstep,"
	@echo "             realtime on a rig), RUNS=$(RUNS), COMPOSE=none|control|all (default: all"
	@echo "             in realtime, none in lockstep), PLANT=sim|emulator|canopen|rig: the simulated"
	@echo "             cylinder, the bench emulator over CAN (PLANT=can too; its valve a DAQ output"
	@echo "             or a CiA 408 device), or the real rig of RIG=config/rigs/<rig>.yaml, armed"
	@echo "             when the operator confirms or ARM=yes; PARAMS=file;"
	@echo "             GAINS=tuned|paper: config/tuned_gains.yaml (default) or Table 2's)"
	@echo "make lint    ruff check, ruff format --check, mypy (strict) on elhs_core and the ROS packages"
	@echo "make test    lint, then pytest tests/"
	@echo "make bench   benchmarks -> results/bench.json, docs/benchmarks-results.md"
	@echo "make profile where the CPU of a real-time run goes (py-spy, per thread) -> results/cpu_profile.json,"
	@echo "             docs/cpu-profile.md"
	@echo "make analyze BAGS=\"runs/a runs/b\"  metrics, figures, tables and one HTML report of bags"
	@echo "make identify BAGS=\"runs/a\"  fit the plant to bags -> results/identify/ (identified.yaml,"
	@echo "             report); record with TRAJECTORY=excitation (pid); PARAMS=file for run/sim/tune"
	@echo "make tune    tune every controller, same method and budget (BUDGET=160 runs a half, dask;"
	@echo "             SCHEDULER=address for a cluster) -> config/tuned_gains.yaml, results/tuning.json"
	@echo "make compare the comparison: every controller on the four experiments, both gain sets, the"
	@echo "             robustness envelope -> results/, docs/results.md"
	@echo "make commission RIG=config/rigs/<rig>.yaml  commission a rig, step by step (bus, sensors,"
	@echo "             DAQ watchdog, estop, polarity, first motion) -> results/commission/<rig>/"
	@echo "make lock    regenerate requirements/lock.txt from requirements/ros-jazzy.txt"
	@echo "make clean   remove build/ install/ log/ (keeps .venv); distclean: also .venv"

setup:
	scripts/setup.sh

# Cheap check used by the targets below: run setup only when a stamp is missing
# or older than what it was made from. setup.sh itself decides which phases run.
$(VENV_STAMP): requirements/lock.txt
	@echo "make: Python environment missing or older than requirements/lock.txt: running setup"
	scripts/setup.sh

$(SETUP_STAMP): $(VENV_STAMP) $(BUILD_INPUTS)
	@echo "make: workspace not built or $(firstword $?) changed: running setup"
	scripts/setup.sh

sim: $(SETUP_STAMP)
	@echo "==> sim: $(or $(CONTROLLER),the default law) on $(TRAJECTORY), $(DURATION) s, preset $(PRESET) -> $(OUT)"
	$(WITH_ENV) python -m elhs_lab.cli sim $(SIM_ARGS)

run: $(SETUP_STAMP)
	@echo "==> run: node suite (plant_sim, edo, controller, recorder) -> $(RUNS)/"
	$(WITH_ENV) python -m elhs_bringup.run $(RUN_ARGS)

lint: $(VENV_STAMP)
	@echo "==> lint: ruff check"
	$(WITH_ENV) ruff check .
	@echo "==> lint: ruff format --check"
	$(WITH_ENV) ruff format --check .
	@echo "==> lint: mypy (strict) the ROS-free packages elhs_core, elhs_lab"
	$(WITH_ENV) mypy src/elhs_core/elhs_core src/elhs_lab/elhs_lab
	@echo "==> lint: mypy the ROS packages (strict but for rclpy's untyped calls)"
	$(WITH_ENV) mypy src/elhs_ros/elhs_ros src/elhs_bringup/elhs_bringup \
		src/elhs_controller/elhs_controller src/elhs_plant_sim/elhs_plant_sim \
		src/elhs_daq_bridge/elhs_daq_bridge

# Two passes: the tests whose subject is not timing on both cores (xdist, a ROS domain
# per worker; a file's tests on one worker, so its module and session fixtures, a
# fresh colcon build or the recorded bags, are made once), then the real-time ones
# alone, one at a time, on a machine left to them. Three workers on two cores: much of
# that pass waits (discovery, processes starting and stopping), and a third worker
# fills it (measured here: 222 s against 263 s with two).
TEST_WORKERS ?= 3
test: $(SETUP_STAMP)
	@$(MAKE) --no-print-directory lint
	@echo "==> test: pytest tests, all but the real-time tests, $(TEST_WORKERS) workers"
	$(WITH_ENV) python -m pytest tests -q -m "not realtime" -n $(TEST_WORKERS) --dist loadfile
	@echo "==> test: pytest tests, the real-time tests, one at a time"
	$(WITH_ENV) python -m pytest tests -q -m realtime -p no:xdist

bench: $(SETUP_STAMP)
	@echo "==> bench: the core -> results/bench.json"
	@mkdir -p results
	$(WITH_ENV) python -m elhs_lab.perf.benchmarks --out results/bench.json
	@echo "==> bench: node suite in real time -> results/bench.json, docs/benchmarks-results.md"
	$(WITH_ENV) python -m elhs_bringup.bench --out results/bench.json \
		--markdown docs/benchmarks-results.md

commission: $(SETUP_STAMP)
	@test -n "$(RIG)" || { echo "make commission: give the rig file, RIG=config/rigs/<rig>.yaml"; exit 2; }
	@echo "==> commission: rig $(RIG), step by step -> results/commission/"
	$(WITH_ENV) python -m elhs_bringup.commission --rig $(RIG)

profile: $(SETUP_STAMP)
	@echo "==> profile: CPU per process, thread and code of a real-time run -> results/cpu_profile.json"
	$(WITH_ENV) python -m elhs_bringup.profile --out results/cpu_profile.json \
		--markdown docs/cpu-profile.md

tune: $(SETUP_STAMP)
	@echo "==> tune: every controller, same method and budget (2 x BUDGET runs each, dask) -> config/tuned_gains.yaml, results/tuning.json"
	$(WITH_ENV) python -m elhs_lab.cli tune --budget $(or $(BUDGET),160) $(if $(PARAMS),--params $(PARAMS))

compare: $(SETUP_STAMP)
	@echo "==> compare: 6 controllers x 4 experiments x 2 gain sets -> results/, docs/results.md"
	$(WITH_ENV) python -m elhs_lab.cli compare

analyze: $(SETUP_STAMP)
	@test -n "$(BAGS)" || { echo 'make analyze: give the bags, e.g. make analyze BAGS="runs/a runs/b"'; exit 2; }
	$(WITH_ENV) python -m elhs_lab.analysis.cli $(BAGS)

identify: $(SETUP_STAMP)
	@test -n "$(BAGS)" || { echo 'make identify: give the bags, e.g. make identify BAGS="runs/a"'; exit 2; }
	$(WITH_ENV) python -m elhs_lab.identification.fit $(BAGS) $(if $(PARAMS),--params $(PARAMS))

lock:
	scripts/update_lock.sh

clean:
	rm -rf build install log

distclean: clean
	rm -rf .venv
