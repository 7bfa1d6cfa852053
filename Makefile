# twip: parameter file -> derivation -> codegen -> generated/ -> verify.
#
#   make             set up .venv if needed, regenerate what is stale, compile the generated C on the
#                    host, compare it with the generated Python and print the summary
#   make generate    regenerate only the generated files whose inputs changed
#   make test        the test suite (what CI runs)
#   make paper-diff  build/paper-diff.md: the paper's printed model against the derivation
#   make paper       build/paper/: the paper's study simulated (Table 7, Figs. 5-12, report.md)
#   make bench       build/bench.md: full, parameter-only and no-op regeneration;
#                    build/bench-closed-loop.md: closed-loop speed against a solve_ivp baseline
#   make clean       remove build/ (generated/ is committed and stays)
#
# Every recipe calls the `twip` CLI, so all of it can be done without make. PYTHON=... uses an
# existing interpreter (with the package installed) instead of .venv.

ifdef PYTHON
VENV :=
else
PYTHON := .venv/bin/python
VENV := .venv/.installed
endif
TWIP := $(PYTHON) -m twip

PARAMS := params/twip.toml
DERIVATION_SRC := $(wildcard derivation/*.py) params/loader.py
CODEGEN_SRC := $(wildcard codegen/*.py codegen/templates/*.in)
MODELS := derived paper

.DELETE_ON_ERROR:
.PHONY: all generate test paper-diff paper bench clean distclean

all: build/summary.txt
	@cat build/summary.txt

$(VENV): pyproject.toml
	python3 -m venv .venv
	.venv/bin/python -m pip install --quiet --upgrade pip
	.venv/bin/python -m pip install --quiet -e '.[test]'
	touch $@

# The symbolic derivation, cached on disk; reruns only when the derivation's source changes.
build/derivation/%.json: $(DERIVATION_SRC) | $(VENV)
	$(TWIP) derive --model $*

# One rule per model and flavour, each making its whole group (C double, C float32, NumPy) at once.
# Baked-in values depend on the parameter file; the run-time-parameter flavour does not.
baked_files = generated/$(1)/twip_$(1).h generated/$(1)/twip_$(1).c \
	generated/$(1)/twip_$(1)_f32.h generated/$(1)/twip_$(1)_f32.c generated/$(1)/baked.py
param_files = generated/$(1)/twip_$(1)_param.h generated/$(1)/twip_$(1)_param.c \
	generated/$(1)/twip_$(1)_param_f32.h generated/$(1)/twip_$(1)_param_f32.c generated/$(1)/param.py

define model_rules
$(call baked_files,$(1)) &: build/derivation/$(1).json $(PARAMS) $(CODEGEN_SRC) | $(VENV)
	$(TWIP) generate --params $(PARAMS) --model $(1) --flavour baked
$(call param_files,$(1)) &: build/derivation/$(1).json $(CODEGEN_SRC) | $(VENV)
	$(TWIP) generate --params $(PARAMS) --model $(1) --flavour param
endef
$(foreach model,$(MODELS),$(eval $(call model_rules,$(model))))

GENERATED := $(foreach model,$(MODELS),$(call baked_files,$(model)) $(call param_files,$(model)))

generate: $(GENERATED)

build/summary.txt: $(GENERATED) $(PARAMS) $(wildcard verify/*.py api/*.py) | $(VENV)
	$(TWIP) summary --params $(PARAMS) --build-dir build/host --out $@

test: | $(VENV)
	$(PYTHON) -m pytest

paper-diff: build/paper-diff.md
	@echo "wrote build/paper-diff.md"

build/paper-diff.md: $(foreach model,$(MODELS),build/derivation/$(model).json) $(PARAMS) verify/paper_diff.py | $(VENV)
	$(TWIP) paper-diff --params $(PARAMS) --out $@

CONTROL := params/control.toml
SCENARIOS := params/scenarios.toml

paper: build/paper/report.md
	@echo "wrote build/paper/ (report.md, table7.csv, table7.md, figures per model)"

build/paper/report.md: $(GENERATED) $(PARAMS) $(CONTROL) $(SCENARIOS) $(wildcard verify/*.py verify/data/*.csv) | $(VENV)
	$(TWIP) paper --params $(PARAMS) --control $(CONTROL) --scenarios $(SCENARIOS) --out build/paper

bench: | $(VENV)
	$(PYTHON) bench/regeneration.py --make "$(MAKE)" --python "$(abspath $(PYTHON))" --out build/bench.md
	$(PYTHON) bench/closed_loop.py --out build/bench-closed-loop.md

clean:
	rm -rf build

distclean: clean
	rm -rf .venv
