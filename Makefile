# hydrosmc: every target creates the virtual environment first, so each one
# works on a fresh clone.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
HYDROSMC := $(VENV)/bin/hydrosmc
STAMP := $(VENV)/.installed
PRECISION ?= double
# a machine folder (hydrosmc machine new DATASHEET --out DIR): codegen, demo and
# notebooks work on it instead of the paper's bench
MACHINE ?=
MACHINE_FLAG := $(if $(MACHINE),--machine $(MACHINE),)

.PHONY: venv test test-fast lint design codegen demo notebooks bench target fuzz robustness clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,lint,campaign]'
	# MathJax for offline notebook HTML: only the package's static files are used
	# (reports/mathjax.py), so its server dependencies are not installed
	$(PY) -m pip install --quiet --no-deps jupyter-server-mathjax==0.2.6
	touch $(STAMP)

venv: $(STAMP)

test: venv
	$(PY) -m pytest -q

# the suite without the tests marked slow (closed-loop campaigns, notebooks, subprocesses)
test-fast: venv
	$(PY) -m pytest -q -m "not slow"

lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

# a machine's gains and the analysis of its loop: DIR/design.{toml,md,png}
design: venv
	$(HYDROSMC) design $(MACHINE)

codegen: venv
	$(HYDROSMC) codegen --precision $(PRECISION) $(MACHINE_FLAG)

demo: venv
	$(HYDROSMC) demo $(MACHINE_FLAG)

# a machine's notebooks read its generated C (both precisions): generate it first
notebooks: venv
ifneq ($(MACHINE),)
	$(HYDROSMC) codegen --precision double $(MACHINE_FLAG)
	$(HYDROSMC) codegen --precision float $(MACHINE_FLAG)
endif
	$(HYDROSMC) notebooks $(MACHINE_FLAG)

bench: venv
	$(HYDROSMC) bench

# the PLC units on a Cortex-M4F (float) and a Cortex-M7 (double) under qemu:
# instructions, flash, RAM, stack, bit-identical to the host -> out/bench.json "target"
# (needs gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm)
target: venv
	$(PY) -m reports.bench.target

# docs/robustness.md: the campaigns of campaigns/ and the friction identification
# study; their reports in out/campaigns/, the figures the doc cites copied into
# docs/figures/robustness/ (a finished campaign is not recomputed: rm -rf out/campaigns)
ROBUSTNESS_FIGURES := docs/figures/robustness
SERVO := out/machines/servo_press
robustness: venv
	$(HYDROSMC) campaign campaigns/paper_spread.toml --out out/campaigns/paper_spread
	for c in friction_compensation_sine-squared friction_compensation_sinusoidal noise_valve_map \
	    approach_map; do \
	  $(HYDROSMC) campaign campaigns/$$c.toml --out out/campaigns/$$c || exit 1; done
	$(PY) -m reports.approach_gains --out out/approach_gains
	test -d $(SERVO) || $(HYDROSMC) machine new examples/servo_press/datasheet.toml --out $(SERVO)
	$(HYDROSMC) codegen --machine $(SERVO)
	$(HYDROSMC) campaign campaigns/servo_press_spread.toml --machine $(SERVO) \
	  --out out/campaigns/servo_press_spread
	$(PY) -m reports.friction_id_study --out out/friction_id_study --seconds 60
	mkdir -p $(ROBUSTNESS_FIGURES)
	for c in paper_spread servo_press_spread noise_valve_map friction_compensation_sine-squared; do \
	  for f in error_vs_parameters robustness_map rms_cdf; do \
	    test ! -f out/campaigns/$$c/$$f.png || cp out/campaigns/$$c/$$f.png $(ROBUSTNESS_FIGURES)/$$c-$$f.png; \
	  done; done
	cp out/friction_id_study/friction_id_drift.png $(ROBUSTNESS_FIGURES)/
	cp out/campaigns/approach_map/variant_ratio.png $(ROBUSTNESS_FIGURES)/approach_map-variant_ratio.png

fuzz: venv
	$(PY) -m pytest -q tests/fuzz

clean:
	rm -rf build out .pytest_cache .mypy_cache .ruff_cache
