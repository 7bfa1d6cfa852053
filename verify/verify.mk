# The verification report: the paper's stability conditions checked for these files, and the vehicle run
# through its own sensors (twip verify).
#   make verify   build/verify/: report.md, report.json, plots; fails naming each failing check

.PHONY: verify

verify: $(GENERATED) $(PARAMS) $(CONTROL) $(SCENARIOS) | $(VENV)
	$(TWIP) verify --params $(PARAMS) --control $(CONTROL) --scenarios $(SCENARIOS) --out build/verify \
		--build-dir build/host
