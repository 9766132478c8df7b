# encircle: reproduce the paper's experiments and run the tests.
# QUICK=1 runs every pipeline at a reduced scale (minutes instead of hours).
# An interrupted training (Ctrl-C, a crash, a closed session) resumes from
# its last checkpoint when the same target is run again.

CARGO ?= cargo
BIN := target/release/encircle
THREADS ?= 2
QUICK ?=

# QUICK runs write to results/quick/ so they never overwrite full-scale results.
ifeq ($(QUICK),1)
  SCALE := --episodes 500 --warmup 5000
  OUT := results/quick
else
  SCALE :=
  OUT := results
endif

FORCE ?=

# $(call train,SPEC,DIR,THREADS): resume DIR if it holds an interrupted run
# (a checkpoint), skip it if it is already trained, else train from scratch.
# FORCE=1 deletes whatever DIR holds and trains again.
define train
	if [ -z "$(FORCE)" ] && [ -f $(2)/checkpoints/latest.ckpt ]; then \
	  echo "== resuming $(2) from its checkpoint"; $(BIN) train --resume $(2) --threads $(3); \
	elif [ -z "$(FORCE)" ] && [ -f $(2)/episodes.csv ]; then \
	  echo "== $(2) is already trained (FORCE=1 retrains it)"; \
	else $(BIN) train $(1) --out $(2) $(SCALE) --threads $(3) $(if $(FORCE),--force); fi
endef

.PHONY: build test bench bench-compare reproduce-sim1 reproduce-sim2 reproduce-sim3 reproduce-all clean

build:
	$(CARGO) build --release --locked

test:
	$(CARGO) test --release --locked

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

reproduce-sim2: build
	@echo "== Sim II: training on random target motion$(if $(QUICK), at reduced scale)"
	@$(call train,reproductions/sim2_moving.ron,$(OUT)/sim2_moving,$(THREADS))
	$(BIN) eval $(OUT)/sim2_moving
	$(BIN) eval $(OUT)/sim2_moving --path circle
	$(BIN) eval $(OUT)/sim2_moving --path figure_eight
	$(BIN) plot $(OUT)/sim2_moving
	$(BIN) replay $(OUT)/sim2_moving --path figure_eight

reproduce-sim3: build
	@echo "== Sim III: robots and escaping target trained together$(if $(QUICK), at reduced scale)"
	@$(call train,reproductions/sim3_escaping.ron,$(OUT)/sim3_escaping,$(THREADS))
	$(BIN) eval $(OUT)/sim3_escaping
	$(BIN) plot $(OUT)/sim3_escaping
	$(BIN) replay $(OUT)/sim3_escaping --with-baseline
	$(BIN) replay $(OUT)/sim3_escaping --episode 7 --with-baseline

reproduce-all: reproduce-sim1 reproduce-sim2 reproduce-sim3

clean:
	$(CARGO) clean
