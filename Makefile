# encircle: reproduce the paper's experiments and run the tests.
# QUICK=1 runs every pipeline at a reduced scale (minutes instead of hours).

CARGO ?= cargo
BIN := target/release/encircle
THREADS ?= 2
QUICK ?=

ifeq ($(QUICK),1)
  SCALE := --episodes 300 --warmup 2000
else
  SCALE :=
endif

.PHONY: build test bench reproduce-sim1 reproduce-sim2 reproduce-sim3 reproduce-all clean

build:
	$(CARGO) build --release --locked

test:
	$(CARGO) test --release --locked

bench: build
	$(BIN) bench --robots 4 --batch 64 --threads 2 --seconds 5

# Sim I: the two experiments (flat and priority reward) run side by side, one core each.
reproduce-sim1: build
	@echo "== Sim I: training both experiments (one core each)$(if $(QUICK), at reduced scale)"
	$(BIN) train reproductions/sim1_no_priority.ron --out results/sim1_no_priority $(SCALE) --threads 1 & \
	p1=$$!; \
	$(BIN) train reproductions/sim1_priority.ron --out results/sim1_priority $(SCALE) --threads 1; s2=$$?; \
	wait $$p1; s1=$$?; test $$s1 -eq 0 -a $$s2 -eq 0
	$(BIN) baseline reproductions/sim1_priority.ron --out results/sim1_priority/baseline --episodes 20

reproduce-sim2: build
	@echo "== Sim II: training on random target motion$(if $(QUICK), at reduced scale)"
	$(BIN) train reproductions/sim2_moving.ron --out results/sim2_moving $(SCALE) --threads $(THREADS)
	$(BIN) baseline reproductions/sim2_moving.ron --out results/sim2_moving/baseline_circle --path circle --episodes 20
	$(BIN) baseline reproductions/sim2_moving.ron --out results/sim2_moving/baseline_figure_eight --path figure_eight --episodes 20

reproduce-sim3: build
	@echo "== Sim III: robots and escaping target trained together$(if $(QUICK), at reduced scale)"
	$(BIN) train reproductions/sim3_escaping.ron --out results/sim3_escaping $(SCALE) --threads $(THREADS)

reproduce-all: reproduce-sim1 reproduce-sim2 reproduce-sim3

clean:
	$(CARGO) clean
