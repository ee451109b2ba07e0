#!/usr/bin/env bash
# Issue 60's ablation slice (./benchmark.sh ablation-slice: TD3 and SAC on PointButton1, 72 runs), seed by seed, two
# runs at a time, from a frozen worktree of one commit (a checkpoint continues only with the code that wrote it),
# into /work/ablation_runs. The first 9 runs (TD3 seed 0) came from efa166f on an EPYC without AVX-512; 56c6931
# gives their numbers there and on a CPU with AVX-512, where efa166f does not (inflight/README.md). Checkpoints
# stay there, outside the repository (a 100k-step run's is tens of MB); complete runs are copied into inflight/ablation_runs (config.json, eval.csv, summary.json: what
# results.py and the skip rule read) by `inflight/run_ablation.sh --sync`. A session that finds /work/ablation_runs
# gone seeds it from inflight/ablation_runs, so the complete runs are skipped and the others start again.
#   setsid nohup inflight/run_ablation.sh > /work/run_ablation.log 2>&1 < /dev/null &   # start or continue
#   kill -TERM "$(pgrep -f inflight/run_ablation.sh)"     # pause: every run stops at a checkpoint
#   inflight/run_ablation.sh --sync                          # copy the complete runs into the repository
set -u
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(dirname "$HERE")"
RUNS=/work/ablation_runs CODE=/work/ablation_code COMMIT=56c6931
export PYTHON="${PYTHON:-$REPO/.venv/bin/python}"

sync_complete() {
  for run in "$RUNS"/SafetyPointButton1-v0__*; do
    [[ -f "$run/summary.json" ]] || continue
    mkdir -p "$HERE/ablation_runs/$(basename "$run")"
    cp "$run/config.json" "$run/eval.csv" "$run/summary.json" "$HERE/ablation_runs/$(basename "$run")/"
  done
}
if [[ "${1:-}" == --sync ]]; then sync_complete; exit 0; fi

if [[ ! -d "$CODE" ]]; then git -C "$REPO" worktree add --detach "$CODE" "$COMMIT" >/dev/null; fi
if [[ ! -d "$RUNS" && -d "$HERE/ablation_runs" ]]; then mkdir -p "$RUNS" && cp -r "$HERE/ablation_runs/." "$RUNS/"; fi
trap 'kill -TERM "$child" 2>/dev/null; wait "$child"; exit 130' TERM INT
for seeds in 0 1 2; do
  "$CODE/benchmark.sh" ablation-slice --seeds "$seeds," --jobs 2 --runs-dir "$RUNS" &
  child=$!
  wait "$child"
  sync_complete
done
