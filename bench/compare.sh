#!/bin/sh
# Side-by-side throughput of the same DDPG workload (n learners, obs 31 ->
# 64 -> 64 -> 64 -> 2 actor, critic -> 1, batch 64, Adam, one update per
# learner per env step) in encircle (SSE2 baseline and widest kernels),
# PyTorch and JAX, in one run, with the ratios. Needs the venv of
# bench/README.md; usage: bench/compare.sh [robots] [seconds] [rounds]
#
# A shared virtual machine drifts by 10 % or more within minutes, so the
# implementations take turns: each round runs all of them once, back to
# back, and the table gives the median of each over the rounds and the
# median of the per-round ratios (each ratio from runs minutes apart).
set -eu
cd "$(dirname "$0")/.."
n=${1:-4}
secs=${2:-10}
rounds=${3:-3}
[ "$rounds" -ge 1 ] || { echo "compare.sh: rounds must be at least 1" >&2; exit 2; }
py=${PY:-.venv-bench/bin/python}
cargo build --release --locked -q
rate() { sed -n 's/.*env_steps_per_s=\([0-9.]*\).*/\1/p'; }
# Column 4 (env-steps/s) of encircle's throughput row for n robots whose
# kernels column is exactly $1 (the per-kernel table below it has other
# words there).
row() { awk -F'|' -v n="$n" -v k="$1" '{gsub(/ /, "", $3)} $2+0 == n && $3 == k {gsub(/ /, "", $4); print $4; exit}'; }
need() { [ -n "$2" ] || { echo "compare.sh: no $1 rate in round $i" >&2; exit 1; }; }
log=$(mktemp)
trap 'rm -f "$log"' EXIT
i=1
while [ "$i" -le "$rounds" ]; do
  enc=$(target/release/encircle bench --robots "$n" --batch 64 --threads 2 --seconds "$secs")
  [ "$i" -eq 1 ] && echo "$enc" && echo
  widest=$(echo "$enc" | awk -F'|' -v n="$n" '{gsub(/ /, "", $3)} $2+0 == n && $3 ~ /^(sse2|avx2|avx512)$/ {k = $3} END {print k}')
  wide=$(echo "$enc" | row "$widest")
  base=$(echo "$enc" | row sse2)
  t1=$("$py" bench/torch_ddpg.py --robots "$n" --batch 64 --threads 1 --obs-dim 31 --seconds "$secs" | rate)
  t2=$("$py" bench/torch_ddpg.py --robots "$n" --batch 64 --threads 2 --obs-dim 31 --seconds "$secs" | rate)
  j2=$("$py" bench/jax_ddpg.py --robots "$n" --batch 64 --threads 2 --obs-dim 31 --seconds "$secs" | rate)
  need encircle "$wide"; need "encircle sse2" "$base"; need "torch 1-thread" "$t1"; need "torch 2-thread" "$t2"; need jax "$j2"
  echo "round $i: encircle $wide, encircle sse2 $base, torch 1t $t1, torch 2t $t2, jax 2t $j2"
  echo "$wide $base $t1 $t2 $j2" >> "$log"
  i=$((i + 1))
done
echo
awk -v n="$n" -v rounds="$rounds" '
  function median(v, k,   i, j, t) {
    for (i = 1; i <= k; i++) for (j = i + 1; j <= k; j++) if (v[j] < v[i]) { t = v[i]; v[i] = v[j]; v[j] = t }
    return k % 2 ? v[(k + 1) / 2] : (v[k / 2] + v[k / 2 + 1]) / 2
  }
  { for (c = 1; c <= 5; c++) { x[c, NR] = $c; r[c, NR] = $1 / $c } }
  END {
    split("encircle, widest kernels, 2 threads|encircle, SSE2 kernels, 2 threads|PyTorch, 1 thread|PyTorch, 2 threads|JAX jit, 2 threads", name, "|")
    printf "| implementation (%d learners, batch 64) | env-steps/s, median of %d | encircle is (median of per-round ratios) |\n", n, rounds
    print "|---|---|---|"
    for (c = 1; c <= 5; c++) {
      for (i = 1; i <= NR; i++) { a[i] = x[c, i]; b[i] = r[c, i] }
      printf "| %s | %.0f | %.2fx |\n", name[c], median(a, NR), median(b, NR)
    }
  }' "$log"
