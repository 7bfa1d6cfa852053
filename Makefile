# twip: parameter file -> derivation -> codegen -> generated/ -> verify.
#
#   make             set up .venv if needed, regenerate what is stale, compile the generated C on the
#                    host, compare it with the generated Python and print the summary
#   make generate    regenerate the generated files whose inputs changed (checks every group)
#   make test        the test suite without its end-to-end tier (CI runs both tiers)
#   make test-slow   the end-to-end tier: the README's commands in a checkout copy, regenerations, builds
#   make lint        ruff over the hand-written Python
#   make paper-diff  build/paper-diff.md: the paper's printed model against the derivation
#   make paper       build/paper/: the paper's study simulated (Table 7, Figs. 5-8 and 10-12, report.md)
#   make verify      build/verify/: the stability conditions checked, the vehicle run with its sensors (report.md)
#   make proofs      certificates/: the SOS region of attraction and Theorems 1-2's box, remade when stale
#   make firmware    build/firmware/: the Cortex-M4F library, example ELFs, PIL ELFs; size and stack report
#   make campaign    build/campaigns/: the shipped Monte Carlo campaigns (campaigns/examples/*.toml) on a
#                    dask LocalCluster of this machine's cores; per campaign runs.parquet and report.md
#   make experiment  build/experiment/: section 6's indoor experiment in simulation (Fig. 15 per estimator
#                    set, the paper's figures beside ours with the noise floor, r_hat over 600 s; report.md)
#   make bench       build/bench.md: full, parameter-only and no-op regeneration;
#                    build/bench-closed-loop.md: closed-loop speed against a solve_ivp baseline;
#                    build/bench-firmware.md: instructions per step on the emulated Cortex-M4F, the loop's
#                    10^6-frame fuzz and its cycles per 1 kHz period and load on an STM32F405;
#                    build/bench-campaign.md: campaign runs per wall second on 1 and 2 workers;
#                    build/bench-timings.md: each make target on a fresh clone, and the README's table
#   make clean       remove build/ (generated/ is committed and stays)
#
# Every recipe calls the `twip` CLI, so all of it can be done without make. PYTHON=... uses an
# existing interpreter (with the package installed) instead of .venv.
#
# There is no .DELETE_ON_ERROR: every twip command writes its outputs to a temporary file and
# renames it, so a failed step leaves the last good files, and a bad parameter file never costs
# a committed file.

ifdef PYTHON
VENV :=
else
PYTHON := .venv/bin/python
VENV := .venv/.installed
endif
TWIP := $(PYTHON) -m twip
# The derivation cache of this checkout, whichever installation of twip runs.
export TWIP_CACHE_DIR := $(CURDIR)/build/derivation

PARAMS := params/twip.toml
# The study's settings; the environment may name others (the tests shorten the scenarios).
CONTROL ?= params/control.toml
SCENARIOS ?= params/scenarios.toml
DERIVATION_SRC := $(wildcard derivation/*.py) params/names.py
CODEGEN_SRC := $(wildcard codegen/*.py codegen/templates/*.in)
MODELS := derived paper
# The generated controllers (twip.derivation.control_laws.COMBINATIONS; a test keeps them equal).
CONTROLLERS := control_p_d control_p_b control_s_d control_s_b control_2s_d control_2s_b \
	control_stw_direct control_rasmc_direct control_l_d control_l_b control_lqr_direct
# The generated estimator steps (twip.derivation.estimators.ESTIMATORS; the same test).
ESTIMATORS := uwb_printed uwb_closed_form uwb_gauss_newton tilt_complementary tilt_kalman encoder_odometry ekf

.PHONY: all generate test test-slow lint paper-diff paper campaign experiment bench clean distclean

all: build/lqr.stamp build/summary.txt
	@cat build/summary.txt

# The LQR baseline's gains are a derived artefact of the vehicle and the [lqr] weights: rewritten in
# place in the control file (comments kept) when a parameter or weight change makes them stale.
build/lqr.stamp: $(PARAMS) $(CONTROL) | $(VENV)
	$(TWIP) lqr --params $(PARAMS) --control $(CONTROL) --write
	@mkdir -p $(@D) && touch $@

# PYTHONWARNINGS silences setuptools' notice on every editable install (a UserWarning of the build
# backend); pip's progress shows as one line per package (Collecting ..., Installing ...), and its
# errors in full.
$(VENV): pyproject.toml
	@echo "setting up .venv: twip and its dependencies (sympy, casadi, numpy, scipy, control, matplotlib, pytest)"
	@start=$$(date +%s); \
	python3 -m venv .venv && \
	.venv/bin/python -m pip install --quiet --disable-pip-version-check --upgrade pip && \
	{ PYTHONWARNINGS=ignore::UserWarning .venv/bin/python -m pip install --disable-pip-version-check \
		--progress-bar off -e '.[test]' 2>&1; echo "pip-status $$?"; } | \
		awk '/^pip-status/ {status = $$2; next} {all = all $$0 "\n"} \
		/^(Collecting|Installing|Successfully)/ {print "  " $$0; fflush()} \
		END {if (status != 0) printf "%s", all; exit status}' && \
	echo "set up .venv in $$(( $$(date +%s) - start )) s"
	@touch $@

# The symbolic derivation, cached on disk in two stages (dynamics, then the control laws); reruns
# only the stages whose sources changed.
build/derivation/%-laws.pickle: $(DERIVATION_SRC) | $(VENV)
	$(TWIP) derive --model $*

# One rule per model and flavour, each making its whole group (C double, C float32, NumPy) at once.
# Baked-in values depend on the parameter file; the run-time-parameter flavour does not.
baked_files = generated/$(1)/twip_$(1).h generated/$(1)/twip_$(1).c \
	generated/$(1)/twip_$(1)_f32.h generated/$(1)/twip_$(1)_f32.c generated/$(1)/baked.py
param_files = generated/$(1)/twip_$(1)_param.h generated/$(1)/twip_$(1)_param.c \
	generated/$(1)/twip_$(1)_param_f32.h generated/$(1)/twip_$(1)_param_f32.c generated/$(1)/param.py

# The firmware's: one file per controller and per estimator.
firmware_files = generated/$(1)/firmware/twip_$(1)_fw.h \
	$(foreach c,$(CONTROLLERS) $(ESTIMATORS),generated/$(1)/firmware/twip_$(1)_fw_$(c).c)

define model_rules
$(call baked_files,$(1)) &: build/derivation/$(1)-laws.pickle $(PARAMS) $(CODEGEN_SRC) | $(VENV)
	$(TWIP) generate --params $(PARAMS) --out generated --model $(1) --flavour baked
$(call firmware_files,$(1)) &: build/derivation/$(1)-laws.pickle $(PARAMS) $(CODEGEN_SRC) | $(VENV)
	$(TWIP) generate --params $(PARAMS) --out generated --model $(1) --flavour firmware
$(call param_files,$(1)) &: build/derivation/$(1)-laws.pickle $(CODEGEN_SRC) | $(VENV)
	$(TWIP) generate --params $(PARAMS) --out generated --model $(1) --flavour param
generated/$(1)/interval.py: build/derivation/$(1)-laws.pickle $(CODEGEN_SRC) | $(VENV)
	$(TWIP) generate --params $(PARAMS) --out generated --model $(1) --flavour interval
endef
$(foreach model,$(MODELS),$(eval $(call model_rules,$(model))))

GENERATED := $(foreach model,$(MODELS),$(call baked_files,$(model)) $(call param_files,$(model)) \
	$(call firmware_files,$(model)) generated/$(model)/interval.py)

# Always asks twip: it compares the input digest recorded in every generated file with the current
# one, so it also repairs files that are newer than their inputs but were made from others.
generate: $(foreach model,$(MODELS),build/derivation/$(model)-laws.pickle) | $(VENV)
	$(TWIP) generate --params $(PARAMS) --out generated

build/summary.txt: $(GENERATED) $(PARAMS) $(CONTROL) $(wildcard verify/*.py *.py simulation/loop/host_build.py) | $(VENV)
	$(TWIP) summary --params $(PARAMS) --control $(CONTROL) --generated generated --build-dir build/host --out $@

# The derivation runs once before the tests (not once per worker); the tests run on every core.
# Two tiers: `make test` leaves out the end-to-end runs (marker slow: a make in a checkout copy,
# the whole study, full regenerations, firmware and CMake builds), `make test-slow` runs just
# those, and CI runs both (.ci/run).
TIER ?= not slow
# PYTHONDONTWRITEBYTECODE is emptied (unset, for Python) for the tests: with it, every worker, and
# every process a test starts (the CLI, a campaign's workers), compiled the checkout's modules and
# re-wrote the tests' assertions again, about 6 s of CPU each; the .pyc files go to the ignored
# __pycache__ folders.
test: $(foreach model,$(MODELS),build/derivation/$(model)-laws.pickle) | $(VENV)
	PYTHONDONTWRITEBYTECODE= $(PYTHON) -m pytest -n auto --dist loadgroup -m "$(TIER)"

test-slow:
	$(MAKE) --no-print-directory test TIER=slow

lint: | $(VENV)
	$(PYTHON) -m ruff check .

paper-diff: build/paper-diff.md

build/paper-diff.md: $(foreach model,$(MODELS),build/derivation/$(model)-laws.pickle) $(PARAMS) verify/paper_diff.py | $(VENV)
	$(TWIP) paper-diff --params $(PARAMS) --out $@

paper: build/paper/report.md

build/paper/report.md: $(GENERATED) $(PARAMS) $(CONTROL) $(SCENARIOS) $(wildcard simulation/*.py simulation/*/*.py simulation/loop/*.c study/*.py study/*.csv) | $(VENV)
	$(TWIP) paper --params $(PARAMS) --control $(CONTROL) --scenarios $(SCENARIOS) --out build/paper

# Each campaign resumes from its folder's shards: a second `make campaign` runs only the runs whose
# inputs or code changed, then rewrites the table and the report.
campaign: $(GENERATED) | $(VENV)
	$(TWIP) campaign campaigns/examples/spread30.toml --out build/campaigns/spread30
	$(TWIP) campaign campaigns/examples/mass.toml --out build/campaigns/mass

# `make` by name, not $(MAKE): make runs a recipe line naming $(MAKE) even under `make -n`.
# Each stage says what it measures as it goes; the last one rewrites the README's timings table.
bench: | $(VENV)
	@echo "bench 1/6: regeneration (full derivation and codegen, parameter-only, no-op make)"
	$(PYTHON) bench/regeneration.py --make make --python "$(abspath $(PYTHON))" --out build/bench.md
	@echo "bench 2/6: the closed loop against a solve_ivp baseline, and the whole study"
	$(PYTHON) bench/closed_loop.py --out build/bench-closed-loop.md
	@echo "bench 3/6: instructions per step on the emulated Cortex-M4F"
	make -s firmware && $(PYTHON) bench/firmware.py --out build/bench-firmware.md
	@echo "bench 4/6: campaign runs per wall second on 1 and 2 workers"
	$(PYTHON) bench/campaign.py --out build/bench-campaign.md
	@echo "bench 5/6: the proofs: the SOS solve against its re-check, and Theorems 1-2's branch and bound"
	$(PYTHON) bench/proofs.py --out build/bench-proofs.md
	@echo "bench 6/6: what a user waits for, on a fresh clone (the README's timings)"
	$(PYTHON) bench/timings.py --out build/bench-timings.md --readme README.md

# Each stage beyond the host keeps its rules in its own folder.
include $(wildcard firmware/firmware.mk verify/verify.mk verify/proofs.mk experiment/experiment.mk)

clean:
	rm -rf build

distclean: clean
	rm -rf .venv
