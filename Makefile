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

.PHONY: venv test demo bench clean

$(STAMP): setup.py setup.cfg package.xml requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps -e .
	$(PY) -c "import gear_modal_ros, numpy, scipy, yaml, rclpy; print('set-up ok:', gear_modal_ros.__file__)"
	touch $@

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

demo: $(STAMP)
	$(VENV)/bin/gear-modal validate
	$(VENV)/bin/gear-modal sweep --model config/paper_case.yaml --harmonics 10 \
	    --omega 100:1500:5 --out $(OUT)/paper_sweep_n10 --plot $(OUT)/plots
	@echo "sweep tables: $(OUT)/paper_sweep_n10.csv, $(OUT)/paper_sweep_n10.npz; figures: $(OUT)/plots/"

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info .pytest_cache
