#!/bin/sh
# Side-by-side throughput of the same DDPG workload (n learners, obs 31 ->
# 64 -> 64 -> 64 -> 2 actor, critic -> 1, batch 64, Adam, one update per
# learner per env step) in encircle (SSE2 baseline and widest kernels),
# PyTorch and JAX, in one run, with the ratios. Needs the venv of
# bench/README.md; usage: bench/compare.sh [robots] [seconds]
set -eu
cd "$(dirname "$0")/.."
n=${1:-4}
secs=${2:-10}
py=${PY:-.venv-bench/bin/python}
cargo build --release --locked -q
rate() { sed -n 's/.*env_steps_per_s=\([0-9.]*\).*/\1/p'; }
enc=$(target/release/encircle bench --robots "$n" --batch 64 --threads 2 --seconds "$secs")
echo "$enc"
ours=$(echo "$enc" | awk -F'|' -v n="$n" '$2+0 == n && $3 !~ /sse2/ {gsub(/ /, "", $4); print $4}')
t1=$("$py" bench/torch_ddpg.py --robots "$n" --batch 64 --threads 1 --obs-dim 31 --seconds "$secs" | rate)
t2=$("$py" bench/torch_ddpg.py --robots "$n" --batch 64 --threads 2 --obs-dim 31 --seconds "$secs" | rate)
j2=$("$py" bench/jax_ddpg.py --robots "$n" --batch 64 --threads 2 --obs-dim 31 --seconds "$secs" | rate)
echo
echo "| implementation | env-steps/s ($n learners, batch 64) | encircle is |"
echo "|---|---|---|"
echo "| encircle, 2 threads | $ours | 1.00x |"
for row in "PyTorch, 1 thread:$t1" "PyTorch, 2 threads:$t2" "JAX jit, 2 threads:$j2"; do
  name=${row%%:*}; r=${row##*:}
  echo "| $name | $r | $(awk -v a="$ours" -v b="$r" 'BEGIN { printf "%.1fx", a / b }') |"
done
