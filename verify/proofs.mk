# The proofs: certificates that `twip verify` re-checks without re-solving (twip.verify.proofs).
#   make proofs   certificates/: the SOS certificate of the LQR inner loop's region of attraction and the
#                 Theorems 1-2 result, remade (SDP solver, branch and bound) when their inputs changed
#
# A certificate is a derived artefact, like generated/: made from the settings files, the derivation and
# the proofs' own code, committed, and remade by this rule when any of them is newer. `twip verify`
# re-checks it and fails, naming this target, when it is stale or does not hold.

.PHONY: proofs

PROOFS_SRC := $(wildcard verify/proofs/*.py)
CERTIFICATES := certificates/lqr_region.json.gz certificates/theorems12.json certificates/bnb_region.json

proofs: $(CERTIFICATES)

$(CERTIFICATES) &: $(PARAMS) $(CONTROL) $(SCENARIOS) $(DERIVATION_SRC) $(PROOFS_SRC) generated/derived/interval.py \
		generated/derived/param.py | $(VENV)
	$(PYTHON) -m twip.verify.proofs certify --if-stale
