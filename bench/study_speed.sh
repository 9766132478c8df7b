#!/bin/bash
# Per-cell throughput of `encircle study --jobs 2` against one cell alone on
# one thread: two Sim I priority cells (seeds 1 and 2, 600 episodes, warm-up
# 5,000), alternated over ROUNDS rounds (default 3). Prints env-steps/s per
# cell from each cell's manifest. Run from the repository root after
# `make build`.
set -euo pipefail
ROUNDS=${1:-3}
B=target/release/encircle
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cat > "$T/speed.ron" <<RON
(
    name: "speed",
    specs: ["$PWD/reproductions/sim1_priority.ron"],
    seeds: [1, 2],
    variants: [(name: "printed", set: [])],
    scale: Some((episodes: Some(600), warmup: Some(5000))),
    set: ["eval.episodes=1"],
)
RON
rate() { python3 -c "import json,sys; t=json.load(open(sys.argv[1]))['stages']['train']; print(round(t['env_steps']/t['wall_seconds']))" "$1/manifest.json"; }
for round in $(seq 1 "$ROUNDS"); do
  rm -rf "$T/lone" "$T/jobs"
  $B study "$T/speed.ron" --out "$T/lone" --cell 0 >/dev/null 2>&1
  echo "round $round: alone $(rate "$T/lone/cells/sim1_priority-printed-s1")"
  $B study "$T/speed.ron" --out "$T/jobs" --jobs 2 >/dev/null 2>&1
  echo "round $round: --jobs 2 cell 0 $(rate "$T/jobs/cells/sim1_priority-printed-s1"), cell 1 $(rate "$T/jobs/cells/sim1_priority-printed-s2")"
done
