# arm workspace: `make demo` and `make test` are all a new user needs.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
ROOT := $(abspath .)
SITE = $(shell $(VPY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
PYVER = $(shell $(VPY) -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")')
PACKAGES := arm_msgs_py arm_sim arm_control arm_bringup
SOURCES := $(shell find src -type f -not -path '*/__pycache__/*' 2>/dev/null)
ACTIVATE := source $(VENV)/bin/activate
AMENT_PATH := $(subst $(eval) ,:,$(foreach p,$(PACKAGES),$(ROOT)/install/$(p)) $(ROOT)/$(VENV))

.PHONY: setup build demo plots sweeps test lint format bench multihost fuzz soak clean clean-cache

FOXGLOVE := tools/foxglove-check
setup: $(VENV)/.deps build

# 1. the virtual environment with every pinned dependency
$(VENV)/.deps: requirements.txt
	@test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -r requirements.txt 2>&1 | grep -v "^WARNING: Location" || true
	@$(VPY) -c "import rclpy, numpy, yaml, mcap, rosbags, sensor_msgs, trajectory_msgs, foxglove, websockets, mujoco" \
		|| { echo "setup: dependency install failed"; exit 1; }
	@touch $@

# the exact parsers Foxglove uses (npm, from the lockfile), for the bag tests only:
# make demo does not need Node.js
$(FOXGLOVE)/node_modules/.installed: $(FOXGLOVE)/package.json $(FOXGLOVE)/package-lock.json
	cd $(FOXGLOVE) && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

# 2. the ament_python packages, built by colcon into install/ (the layout ros2 run needs)
build: install/.built

install/.built: $(VENV)/.deps $(SOURCES) tools/ros2 Makefile
	@rm -rf build install
	@mkdir -p log
	@COLCON_LOG_PATH=log $(VENV)/bin/colcon build --base-paths src --build-base build \
		--install-base install --event-handlers console_cohesion- summary- \
		> log/colcon-build.txt 2>&1 || { mkdir -p log; cat log/colcon-build.txt; exit 1; }
	@for p in $(PACKAGES); do \
		test -f install/$$p/share/ament_index/resource_index/packages/$$p \
			|| { echo "setup: colcon did not build $$p as ament_python"; exit 1; }; done
	@# make the installed modules importable from the venv, and point the ament index
	@# at the packages and at the venv prefix (where the ROS wheels put their share/)
	@printf '%s\n' $(foreach p,$(PACKAGES),$(ROOT)/install/$(p)/lib/$(PYVER)/site-packages) \
		> $(SITE)/arm_workspace.pth
	@sed -i '/# >>> arm workspace >>>/,/# <<< arm workspace <<</d' $(VENV)/bin/activate
	@{ echo '# >>> arm workspace >>>'; \
	   echo 'export AMENT_PREFIX_PATH="$(AMENT_PATH)"'; \
	   echo 'export ROS_AUTOMATIC_DISCOVERY_RANGE="$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"'; \
	   echo '# <<< arm workspace <<<'; } >> $(VENV)/bin/activate
	@# the minimal `ros2` stand-in (run, param), never over a real ros2
	@if PATH="$$(echo "$$PATH" | tr ':' '\n' | grep -v "$(ROOT)/$(VENV)/bin" | paste -sd:)" \
		command -v ros2 >/dev/null 2>&1; then \
		echo "setup: a real ros2 is installed; not installing the stand-in"; rm -f $(VENV)/bin/ros2; \
	else sed '1s|.*|#!$(ROOT)/$(VPY)|' tools/ros2 > $(VENV)/bin/ros2 && chmod +x $(VENV)/bin/ros2; fi
	@# compile the numeric core once, into its cache (first run: about 2.5 minutes on 2 vCPUs)
	@$(VPY) -m arm_control.warm_cache config/scenarios/*.yaml
	@touch $@
	@echo "setup: built $(PACKAGES) into install/"

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: setup
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

test: setup $(FOXGLOVE)/node_modules/.installed lint
	$(ACTIVATE) && python -m pytest

# the fuzz suites with many more cases than make test's 500 per surface (ARM_FUZZ_EXAMPLES)
ARM_FUZZ_EXAMPLES ?= 20000
fuzz: setup
	$(ACTIVATE) && ARM_FUZZ_EXAMPLES=$(ARM_FUZZ_EXAMPLES) python -m pytest -q tests/test_fuzz.py tests/test_fuzz_live.py

# real time at 1 kHz, recorded, with the bridge and a client reading everything, for
# SOAK_MINUTES in each mode, composed (the controller in the simulator's loop) then
# processes: a row a minute (memory, descriptors, CPU, late ticks, answered share, p99)
# and the last five minutes against the first five (SOAK_MODES=composed: one mode only)
SOAK_MINUTES ?= 30
SOAK_MODES ?= composed processes
soak: setup
	mkdir -p bags
	$(ACTIVATE) && for mode in $(SOAK_MODES); do \
	  python tools/soak.py --minutes $(SOAK_MINUTES) --json bags/soak-$$mode.json \
	    $$( [ $$mode = composed ] && echo --composed ) || exit 1; done

bench: setup $(VENV)/.bench-deps
	$(ACTIVATE) && python bench/run.py

# the graph across three hosts (network namespaces; skips without root): figures in
# bags/multihost.json and printed
multihost: setup
	$(ACTIVATE) && python -m pytest tests/test_multihost.py -v -p no:cacheprovider
	@$(VPY) -c "import json; d = json.load(open('bags/multihost.json')); [print(f'{k:45s} {v}') for k, v in d.items()]" 2>/dev/null || true

# the benchmarks' own extra dependencies (bench/requirements.txt; none today: MuJoCo, their
# peer, is the simulator's second engine and comes with requirements.txt)
$(VENV)/.bench-deps: bench/requirements.txt $(VENV)/.deps
	$(VPY) -m pip install --quiet --disable-pip-version-check -r bench/requirements.txt 2>&1 | grep -v "^WARNING: Location" || true
	@touch $@

# q5 through the ROS graph (composed, lockstep: bringup's default), recorded to bags/demo, analysed
DEMO_SCENARIO ?= config/scenarios/q5_obstacle_avoidance.yaml
demo: setup
	@rm -rf bags/demo
	$(ACTIVATE) && ros2 run arm_bringup bringup $(DEMO_SCENARIO) --record bags/demo --quiet
	$(ACTIVATE) && ros2 run arm_control analyze bags/demo --out bags/demo/analysis
	@layout=config/foxglove/$(notdir $(basename $(DEMO_SCENARIO))).json; test -f $$layout || layout=config/foxglove/arm.json; \
		echo "demo: bag in bags/demo (open it in Foxglove with the layout $$layout), plots in bags/demo/analysis"

# the shipped sweeps (config/sweeps/) on a local Dask cluster, and Q2's gains tuned by Optuna,
# their plots and summaries into
# docs/plots/sweeps/<sweep>/ (SWEEP_ARGS: e.g. --workers 1, --scheduler tcp://HOST:8786)
SWEEPS := q2_gains q4_mass_error q5_speed_margin
sweeps: setup
	@for s in $(SWEEPS); do \
		$(ACTIVATE) && python -m arm_control.sweep config/sweeps/$$s.yaml --out bags/sweeps/$$s $(SWEEP_ARGS) || exit 1; \
		mkdir -p docs/plots/sweeps/$$s && cp bags/sweeps/$$s/*.png bags/sweeps/$$s/summary.txt bags/sweeps/$$s/best.yaml docs/plots/sweeps/$$s/; done
	$(ACTIVATE) && python -m arm_control.sweep config/sweeps/q2_gains.yaml --optimize joint_rms_deg \
		--constraint 'peak_torque_Nm <= 150' --trials 40 --out bags/sweeps/q2_gains_tuned $(SWEEP_ARGS)
	mkdir -p docs/plots/sweeps/q2_gains_tuned && cp bags/sweeps/q2_gains_tuned/*.png \
		bags/sweeps/q2_gains_tuned/summary.txt bags/sweeps/q2_gains_tuned/best.yaml docs/plots/sweeps/q2_gains_tuned/

# the README's figures: every scenario through the graph, recorded and analysed into docs/plots/
SCENARIOS := q2_joint_space q3_operational_space q4_task_hierarchy q5_obstacle_avoidance redundant_7link panda_reach panda_obstacles ur5_reach
plots: setup
	@for s in $(SCENARIOS); do \
		rm -rf bags/$$s && $(ACTIVATE) && ros2 run arm_bringup bringup config/scenarios/$$s.yaml --record bags/$$s --quiet \
		&& ros2 run arm_control analyze bags/$$s --out docs/plots/$$s > /dev/null || exit 1; \
		rm -f docs/plots/$$s/metrics.json.tmp; done
	@for s in q2_joint_space q3_operational_space q4_task_hierarchy; do \
		rm -rf bags/$${s}_observer && $(ACTIVATE) && ros2 run arm_bringup bringup config/scenarios/$$s.yaml \
			--params config/observer_on.yaml --record bags/$${s}_observer --quiet \
		&& ros2 run arm_control analyze bags/$$s --compare bags/$${s}_observer --out docs/plots/observer/$$s > /dev/null || exit 1; done
	@rm -rf bags/drill && $(ACTIVATE) && ros2 run arm_bringup bringup config/scenarios/q5_obstacle_avoidance.yaml \
		--params config/drills/q5_lose_barrier.yaml --record bags/drill --quiet \
		&& ros2 run arm_control analyze bags/drill --out docs/plots/drill > /dev/null
	@echo "plots: docs/plots/<scenario>/*.png, docs/plots/observer/<scenario>/compare.png, docs/plots/drill/"

clean:
	rm -rf build install log $(VENV)

# the compiled kernels (arm_sim.jit: keyed by their sources, so never stale; this frees the space)
clean-cache:
	rm -rf "$${ARM_KERNEL_CACHE:-$${XDG_CACHE_HOME:-$$HOME/.cache}/arm/kernels}"
