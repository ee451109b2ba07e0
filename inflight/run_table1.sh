#!/usr/bin/env bash
# Issue 69's Table 1 slice (./benchmark.sh table1-slice: the six off-policy algorithms on PointCircle1, 3 seeds,
# 100k steps, 18 runs) across sessions: two runs at a time (one a core), from a frozen worktree of one commit (a
# checkpoint continues only with the code that wrote it), into /work/table1_runs. A machine is not always handed to
# the next session, so each complete run's config.json, eval.csv and summary.json is kept in the repository, in
# inflight/table1/; checkpoints stay outside it (/work/table1_runs), with a stopped run's checkpoint.json, config.json
# and eval.csv copied there to say where it stood. A session that finds /work/table1_runs gone seeds it from
# inflight/table1/: complete runs are skipped, and a run whose checkpoint went with the machine starts again. It
# runs the paper's stack from the repository's .venv (README's install line with Python 3.11:
# `PYENV_VERSION=3.11.7 python3 -m venv .venv && ...`), or $PYTHON.
#   setsid nohup inflight/run_table1.sh > /work/table1_bench.log 2>&1 < /dev/null &   # start or continue
#   inflight/run_table1.sh --pause    # every run stops at a checkpoint (SIGTERM); then the copy below
#   inflight/run_table1.sh --sync     # copy complete runs (and where stopped runs stand) into inflight/table1
set -u
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(dirname "$HERE")"
RUNS=/work/table1_runs CODE=/work/table1_code COMMIT=f0e4fdd KEPT="$HERE/table1"
export PYTHON="${PYTHON:-$REPO/.venv/bin/python}"

sync_runs() {
  local run name
  for run in "$RUNS"/SafetyPointCircle1-v0__*; do
    [[ -d "$run" ]] || continue
    name="$(basename "$run")"
    if [[ -f "$run/summary.json" ]]; then
      rm -rf "${KEPT:?}/$name" && mkdir -p "$KEPT/$name"
      cp "$run/config.json" "$run/eval.csv" "$run/summary.json" "$KEPT/$name/"
    elif [[ -f "$run/checkpoint.pt" && -f "$run/checkpoint.json" ]]; then
      mkdir -p "$KEPT/$name"
      cp "$run/config.json" "$run/eval.csv" "$run/checkpoint.json" "$KEPT/$name/"
    fi
  done
}

case "${1:-}" in
  --sync) sync_runs; exit 0 ;;
  --pause)
    pkill -TERM -f "benchmark.sh table1-slice" || true
    pkill -TERM -f "$CODE/oprl_cleanrl/" || true  # each run itself: benchmark.sh's Ctrl-C to its jobs did not stop them
    while pgrep -f "$CODE/oprl_cleanrl/" >/dev/null; do sleep 1; done
    sync_runs
    exit 0 ;;
  "") ;;
  *) echo "usage: inflight/run_table1.sh [--pause | --sync]" >&2; exit 2 ;;
esac

if [[ ! -d "$CODE" ]]; then git -C "$REPO" worktree add --detach "$CODE" "$COMMIT" >/dev/null; fi
if [[ ! -d "$RUNS" && -d "$KEPT" ]]; then  # complete runs only: a stopped run's checkpoint went with the machine
  mkdir -p "$RUNS"
  for run in "$KEPT"/*/; do [[ -f "$run/summary.json" ]] && cp -r "$run" "$RUNS/"; done
fi
mkdir -p "$RUNS"
"$CODE/benchmark.sh" table1-slice --jobs 2 --runs-dir "$RUNS"
status=$?
sync_runs
exit "$status"
