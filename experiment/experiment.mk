# Section 6 of the paper, the indoor experiment, in simulation (twip experiment; included by the
# top-level Makefile, run from the checkout's root).
#   make experiment   build/experiment/: report.md, fig15_<set>.png per estimator set, r_hat.png,
#                     figures.csv, runs/*.npz (30 s per run, the r_hat runs 600 s each; each set once more
#                     with controller and estimators on the emulated MCU), on every core
# EXPERIMENT names another experiment file.

EXPERIMENT ?= params/experiment.toml

.PHONY: experiment

experiment: build/experiment/report.md

build/experiment/report.md: $(GENERATED) $(EXPERIMENT) $(wildcard params/*.toml) $(FW_PIL) \
		$(wildcard simulation/*.py simulation/*/*.py experiment/*.py params/*.py) | $(VENV)
	$(TWIP) experiment --experiment $(EXPERIMENT) --out build/experiment --build-dir build/host \
		--pil-elf $(FW_PIL) --workers $(shell nproc 2>/dev/null || echo 1)
