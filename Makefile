# encircle: reproduce the paper's experiments and run the tests.
# QUICK=1 runs every pipeline at a reduced scale (minutes instead of hours).
# `make reproduce-sim1` trains both Sim I experiments at the paper's scale
# (about 40 minutes on two cores), evaluates, plots, and verifies every file
# against the committed results.
# An interrupted training (Ctrl-C, a crash, a closed session) resumes from
# its last checkpoint when the same target is run again.

CARGO ?= cargo
BIN := target/release/encircle
THREADS ?= 2
QUICK ?=

# Reproduce targets train from scratch into a fresh, git-ignored directory
# ($(OUT)) and finish by checking every output file against the committed
# run in $(REF) (the sha256 recorded in its manifest.json). QUICK=1 runs the
# same pipeline at a reduced scale and checks it against results/quick/.
ifeq ($(QUICK),1)
  SCALE := --episodes 500 --warmup 5000
  OUT := runs/reproduce-quick
  REF := results/quick
else
  SCALE :=
  OUT := runs/reproduce
  REF := results
endif

FORCE ?=

# $(call train,SPEC,DIR,THREADS): resume DIR if it holds an interrupted run
# (a checkpoint), skip it if this pipeline already trained it, else train
# from scratch. FORCE=1 deletes whatever DIR holds and trains again.
define train
	if [ -z "$(FORCE)" ] && [ -f $(2)/checkpoints/latest.ckpt ]; then \
	  echo "== resuming $(2) from its checkpoint"; $(BIN) train --resume $(2) --threads $(3); \
	elif [ -z "$(FORCE)" ] && [ -f $(2)/episodes.csv ]; then \
	  echo "== $(2) is already trained (FORCE=1 retrains it)"; \
	else $(BIN) train $(1) --out $(2) $(SCALE) --threads $(3) --force; fi
endef

# $(call verify,RUN...): one VERIFIED/DIFFERS line per run against $(REF).
define verify
	$(BIN) verify $(1) --against $(REF)
endef

.PHONY: build test python-test bench bench-compare reproduce-sim1 reproduce-sim2 reproduce-sim3 reproduce-all reproduce-claims reproduce-td3-sim1 reproduce-python-example claims-readme figures store-results clean

build:
	$(CARGO) build --release --locked

# The crash tests need the fault-injection hooks, which release builds lack.
# Then the Python package's tests (python-test); both run, either failing
# fails the target.
test:
	@status=0; $(CARGO) test --release --locked --no-fail-fast --features fault-injection || status=1; \
	$(MAKE) --no-print-directory python-test || status=1; exit $$status

# The Python package (python/), installed with pip exactly as the README
# says into a virtual environment under target/, with the pinned versions of
# python/constraints.txt (run from the top, so that the installed package is
# the one imported); its tests hold Python-driven episodes against the
# CLI binary built above. Then the Rust unit tests of the binding crate
# (its stepping thread pool).
PYENV ?= target/pyenv
PY := $(PYENV)/bin/python
python-test:
	@test -x $(PY) || python3 -m venv $(PYENV)
	$(PY) -m pip install -q --disable-pip-version-check -c python/constraints.txt -r python/requirements-test.txt
	$(PY) -m pip install -q --disable-pip-version-check -c python/constraints.txt ./python
	test -x target/release/encircle || $(CARGO) build --release --locked
	ENCIRCLE_BIN=$(CURDIR)/target/release/encircle $(PY) -m pytest -q -p no:cacheprovider python/tests
	$(CARGO) test --release --locked -p encircle-python --lib

bench: build
	$(BIN) bench --batch 64 --threads 2 --seconds 3

# The same workload in encircle, PyTorch and JAX side by side (needs the
# Python venv of bench/README.md).
bench-compare: build
	bench/compare.sh 4 10 3

# Sim I: the two experiments (flat and priority reward) train side by side,
# one core each; then both are evaluated and plotted, and compared on one figure.
reproduce-sim1: build
	@echo "== Sim I: training both experiments (one core each)$(if $(QUICK), at reduced scale)"
	@( $(call train,reproductions/sim1_no_priority.ron,$(OUT)/sim1_no_priority,1) ) & p1=$$!; \
	( $(call train,reproductions/sim1_priority.ron,$(OUT)/sim1_priority,1) ); s2=$$?; \
	wait $$p1; s1=$$?; test $$s1 -eq 0 -a $$s2 -eq 0
	$(BIN) eval $(OUT)/sim1_no_priority
	$(BIN) eval $(OUT)/sim1_priority
	$(BIN) plot $(OUT)/sim1_no_priority $(OUT)/sim1_priority --compare $(OUT)/sim1_comparison.png
	$(BIN) replay $(OUT)/sim1_priority --with-baseline
	@$(call verify,$(OUT)/sim1_no_priority $(OUT)/sim1_priority)
	@if cmp -s $(OUT)/sim1_comparison.png $(REF)/sim1_comparison.png; then \
	  echo "VERIFIED $(OUT)/sim1_comparison.png: identical to $(REF)/sim1_comparison.png"; \
	else echo "DIFFERS  $(OUT)/sim1_comparison.png: not identical to $(REF)/sim1_comparison.png"; exit 1; fi

reproduce-sim2: build
	@echo "== Sim II: training on random target motion$(if $(QUICK), at reduced scale)"
	@$(call train,reproductions/sim2_moving.ron,$(OUT)/sim2_moving,$(THREADS))
	$(BIN) eval $(OUT)/sim2_moving
	$(BIN) eval $(OUT)/sim2_moving --path circle
	$(BIN) eval $(OUT)/sim2_moving --path figure_eight
	$(BIN) plot $(OUT)/sim2_moving
	$(BIN) replay $(OUT)/sim2_moving --path figure_eight
	@$(call verify,$(OUT)/sim2_moving)

reproduce-sim3: build
	@echo "== Sim III: robots and escaping target trained together$(if $(QUICK), at reduced scale)"
	@$(call train,reproductions/sim3_escaping.ron,$(OUT)/sim3_escaping,$(THREADS))
	$(BIN) eval $(OUT)/sim3_escaping
	$(BIN) plot $(OUT)/sim3_escaping
	$(BIN) replay $(OUT)/sim3_escaping --with-baseline
	$(BIN) replay $(OUT)/sim3_escaping --episode 7 --with-baseline
	@$(call verify,$(OUT)/sim3_escaping)

reproduce-all: reproduce-sim1 reproduce-sim2 reproduce-sim3

# The paper's claims decided over seeds (reproductions/claims.ron): every
# cell of the claims study (115 cells: Sim I and II 2,500 episodes, Sim III
# 5,000; about 4.5 hours on two cores here; a finished cell is skipped, an
# interrupted one resumed), then the
# report into a git-ignored $(CLAIMS_OUT). The check: every cell's full
# outputs against the sha256 digests of its committed compact cell, and the
# report's deterministic files (REPORT.md, verdicts.csv, summary.md) against
# results/claims/ (compute.md holds wall times and differs by design).
# QUICK=1 runs the smoke study (5 seeds, tiny cells, under a minute) and
# checks its REPORT.md against results/quick/claims/. To add finished cells
# to the committed report instead, run `encircle report runs/claims`.
ifeq ($(QUICK),1)
  CLAIMS_STUDY := reproductions/studies/claims_smoke.ron
  CLAIMS_RUNS := runs/claims-quick
  CLAIMS_OUT := runs/claims-quick/report
  CLAIMS_REF := results/quick/claims
  CLAIMS_FILES := REPORT.md
else
  CLAIMS_STUDY := reproductions/studies/claims_rerun.ron
  CLAIMS_RUNS := runs/claims
  CLAIMS_OUT := runs/claims/report
  CLAIMS_REF := results/claims
  CLAIMS_FILES := REPORT.md verdicts.csv summary.md
endif

reproduce-claims: build
	@echo "== claims study $(CLAIMS_STUDY): $$($(BIN) study $(CLAIMS_STUDY) --list | wc -l) cells, $(THREADS) at a time"
	$(BIN) study $(CLAIMS_STUDY) --out $(CLAIMS_RUNS) --jobs $(THREADS)
	$(BIN) report $(CLAIMS_RUNS) --study $(CLAIMS_STUDY) --out $(CLAIMS_OUT)
ifneq ($(QUICK),1)
	@$(BIN) verify $(CLAIMS_RUNS)/cells/* --against $(CLAIMS_REF)/cells
endif
	@status=0; for f in $(CLAIMS_FILES); do 	  if cmp -s $(CLAIMS_OUT)/$$f $(CLAIMS_REF)/$$f; then echo "VERIFIED $(CLAIMS_OUT)/$$f: identical to $(CLAIMS_REF)/$$f"; 	  else echo "DIFFERS  $(CLAIMS_OUT)/$$f: not identical to $(CLAIMS_REF)/$$f"; status=1; fi; 	done; exit $$status

# The worked example of claims decided on a policy trained in Python
# (README, "From Python"): Stable-Baselines3's TD3 trained on the study's
# sb3_td3 cells by examples/python/sb3_td3_sim1.py, beside the claims
# study's committed DDPG cells (copied, not trained again), reported into
# results/python_sb3. Needs a Python with the package and SB3 installed:
# `pip install ./python stable-baselines3==2.9.2` (torch comes with it);
# PYEXAMPLE=path/to/python. About 10 minutes a TD3 cell here.
PYEXAMPLE ?= python3
PYEXAMPLE_RUNS ?= runs/sb3_td3_study
reproduce-python-example: build
	@mkdir -p $(PYEXAMPLE_RUNS)/cells
	@for c in results/claims/cells/sim1_priority-base-s* results/claims/cells/sim1_priority-remedied-s*; do \
	  [ -d $(PYEXAMPLE_RUNS)/cells/$$(basename $$c) ] || cp -r $$c $(PYEXAMPLE_RUNS)/cells/; done
	$(PYEXAMPLE) examples/python/sb3_td3_sim1.py --study examples/python/sb3_td3_study.ron --out $(PYEXAMPLE_RUNS)
	$(BIN) report $(PYEXAMPLE_RUNS) --claims examples/python/sb3_td3_claims.ron --out results/python_sb3

# TD3 beside DDPG on Sim I with priority (reproductions/studies/td3_sim1.ron):
# 10 cells of 2,500 episodes (about 10 minutes on two cores here; a
# finished cell is skipped), then the study's aggregate, which is checked
# file by file against results/td3_sim1/; the DDPG cells are the claims
# study's own and are checked against its committed compact cells.
TD3_RUNS := runs/td3_sim1
TD3_FILES := cells.csv evals.csv variants.csv variants.md training_sim1_priority.png
reproduce-td3-sim1: build
	$(BIN) study reproductions/studies/td3_sim1.ron --out $(TD3_RUNS) --jobs $(THREADS)
	$(BIN) study reproductions/studies/td3_sim1.ron --out $(TD3_RUNS) --aggregate
	@$(BIN) verify $(TD3_RUNS)/cells/sim1_priority-base-s* --against results/claims/cells
	@status=0; for f in $(TD3_FILES); do \
	  if cmp -s $(TD3_RUNS)/aggregate/$$f results/td3_sim1/$$f; then echo "VERIFIED $(TD3_RUNS)/aggregate/$$f: identical to results/td3_sim1/$$f"; \
	  else echo "DIFFERS  $(TD3_RUNS)/aggregate/$$f: not identical to results/td3_sim1/$$f"; status=1; fi; \
	done; exit $$status

# Copy the verdict table of results/claims/summary.md into README.md,
# between the claims markers (tests/claims.rs checks that they match).
claims-readme:
	@awk 'BEGIN { while ((getline l < "results/claims/summary.md") > 0) t = t l "\n" } \
	  /<!-- claims:begin/ { print; printf "%s", t; skip = 1; next } /<!-- claims:end/ { skip = 0 } !skip' README.md > README.md.tmp && mv README.md.tmp README.md
	@echo "README.md: verdict table from results/claims/summary.md"

# Re-plot every figure of the committed results from their CSV files alone
# (seconds; no training). `make test` checks they come out byte-identical.
figures: build
	$(BIN) plot $(REF)/sim1_no_priority $(REF)/sim1_priority --compare $(REF)/sim1_comparison.png
	$(BIN) plot $(REF)/sim2_moving
	$(BIN) plot $(REF)/sim3_escaping

# After a deliberate change of results: replace the committed runs in $(REF)
# with the reproduced ones in $(OUT) (policies, logs, figures, manifests).
store-results:
	@for r in sim1_no_priority sim1_priority sim2_moving sim3_escaping; do \
	  test -f $(OUT)/$$r/manifest.json || { echo "$(OUT)/$$r is not a finished run; run make reproduce-all$(if $(QUICK), QUICK=1) first"; exit 1; }; done
	mkdir -p $(REF)
	for r in sim1_no_priority sim1_priority sim2_moving sim3_escaping; do rm -rf $(REF)/$$r && cp -r $(OUT)/$$r $(REF)/$$r; done
	cp $(OUT)/sim1_comparison.png $(REF)/sim1_comparison.png

clean:
	$(CARGO) clean
