# One entry point for set-up, tests, demo and benchmarks. Everything lives in .venv.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out

# DDS must never leave this machine; every target that may start rclpy gets its own domain.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 1 )))
export MPLBACKEND := Agg

.PHONY: venv test demo demo-fleet validate sweep bench clean

$(STAMP): setup.py setup.cfg package.xml requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	$(PY) -c "import gear_modal_ros, numpy, scipy, yaml, rclpy; print('set-up ok:', gear_modal_ros.__file__)"
	$(PY) -c "from gear_modal_ros.model.generators import warm_up; warm_up(); from gear_modal_ros.monitor.decision import load_kernels; load_kernels(); print('compiled kernels cached')"
	-$(VENV)/bin/rerun analytics disable > /dev/null 2>&1
	touch $@

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

demo: $(STAMP)
	rm -rf $(OUT)/demo_bag $(OUT)/replay $(OUT)/drivetrain_bag $(OUT)/drivetrain_replay
	$(VENV)/bin/gear-modal make-demo-bag --out $(OUT)/demo_bag
	$(VENV)/bin/gear-modal replay $(OUT)/demo_bag --params config/monitor.yaml --out $(OUT)/replay
	@echo
	@echo "== the GRC 750 kW drivetrain: three stages, one rotor-speed topic =="
	$(VENV)/bin/gear-modal make-demo-bag --drivetrain --out $(OUT)/drivetrain_bag
	$(VENV)/bin/gear-modal replay $(OUT)/drivetrain_bag --params config/grc750_monitor.yaml \
	    --out $(OUT)/drivetrain_replay
	@echo
	@echo "demo bag:  $(OUT)/demo_bag (rosbag2 MCAP)"
	@echo "outputs:   $$(ls -d $(OUT)/replay/replay_*)/bag (MCAP), $$(ls $(OUT)/replay/replay_*/*.rrd)"
	@echo "viewer:    $(VENV)/bin/rerun $$(ls $(OUT)/replay/replay_*/*.rrd)"
	@echo "drivetrain: $(OUT)/drivetrain_bag; viewer: $(VENV)/bin/rerun $$(ls $(OUT)/drivetrain_replay/replay_*/*.rrd)"

# a synthetic fleet of three turbines (one damaged bag) on a local 2-worker Ray; exit 1 is
# the damaged bag being reported, as it should be
demo-fleet: $(STAMP)
	rm -rf $(OUT)/demo_fleet $(OUT)/fleet
	$(VENV)/bin/gear-modal make-demo-fleet --out $(OUT)/demo_fleet
	-$(VENV)/bin/gear-modal fleet $(OUT)/demo_fleet/fleet.yaml --out $(OUT)/fleet --workers 2
	$(PY) -c "import duckdb; print(duckdb.connect('$(OUT)/fleet/fleet.duckdb', read_only=True).sql('SELECT turbine, zone, cause, round(time_inside_s, 1) AS inside_s, entries, round(time_warned_s, 1) AS warned_s FROM zone_exposure WHERE monitored AND entries > 0 ORDER BY turbine, zone'))"

validate: $(STAMP)
	$(VENV)/bin/gear-modal validate --plot $(OUT)/plots

sweep: $(STAMP)
	$(VENV)/bin/gear-modal sweep --model config/paper_case.yaml --harmonics 10 \
	    --omega 100:1500:5 --out $(OUT)/paper_sweep_n10 --plot $(OUT)/plots

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# the demo recording in the real Rerun viewer (Xvfb + Mesa Vulkan, installed if missing)
.PHONY: screenshots
screenshots: $(STAMP)
	VENV=$(VENV) OUT=$(OUT) MAKE="$(MAKE)" sh tools/screenshots.sh

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info .pytest_cache
