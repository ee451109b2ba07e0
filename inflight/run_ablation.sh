#!/usr/bin/env bash
# Issue 60's ablation slice (./benchmark.sh ablation-slice: TD3 and SAC on PointButton1, 72 runs), two runs at a
# time, from a frozen worktree of one commit (a checkpoint continues only with the code that wrote it),
# into /work/ablation_runs. The first 9 runs (TD3 seed 0) came from efa166f on an EPYC without AVX-512; 56c6931
# gives their numbers there and on a CPU with AVX-512, where efa166f does not (inflight/README.md). Checkpoints
# stay there, outside the repository (a 100k-step run's is tens of MB); complete runs are copied into
# inflight/ablation_runs (config.json, eval.csv, summary.json: what results.py and the skip rule read) as they end,
# and by `inflight/run_ablation.sh --sync`. A session that finds /work/ablation_runs
# gone seeds it from inflight/ablation_runs, so the complete runs are skipped and the others start again.
#   UNTIL=$(date -d 18:45 +%s) setsid nohup inflight/run_ablation.sh > /work/run_ablation.log 2>&1 < /dev/null &
#                                                          # start or continue; UNTIL: when this session ends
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
# Two runs at a time (one a core), each chosen when a core frees by next_ablation_run.py: of those expected to
# end before UNTIL (this session's end, seconds since the epoch; unset: no end) one that continues a checkpoint, else
# the longest; the shortest where none fits.
UNTIL="${UNTIL:-}"
declare -A RUNNING=()  # pid -> command of each run going
# the commands still to do, and (on stderr) which checkpoint each continues
todo() { "$CODE/benchmark.sh" ablation-slice --jobs 2 --runs-dir "$RUNS" --dry-run 2>&1; }
pause() {  # every run writes a checkpoint at SIGTERM and stops
  local pid
  for pid in "${!RUNNING[@]}"; do kill -TERM "$pid" 2>/dev/null; done
  wait
  sync_complete
  exit 130
}
trap pause TERM INT
mkdir -p "$RUNS/logs"
while true; do
  for pid in "${!RUNNING[@]}"; do kill -0 "$pid" 2>/dev/null || unset "RUNNING[$pid]"; done
  args=(--runs-dir "$RUNS")
  if [[ -n "$UNTIL" ]]; then args+=(--until "$UNTIL"); fi
  for pid in "${!RUNNING[@]}"; do args+=(--running "${RUNNING[$pid]}"); done
  cmd="$(todo | "$PYTHON" "$HERE/next_ablation_run.py" "${args[@]}")"
  if [[ -z "$cmd" ]]; then
    if [[ ${#RUNNING[@]} -eq 0 ]]; then break; fi
    wait -n || true
    sync_complete
    continue
  fi
  log="$RUNS/logs/$(sed -E 's/.*--seed ([0-9]+) --exp-name ([^ ]+).*/SafetyPointButton1-v0__\2__\1/' <<<"$cmd").log"
  if [[ -e "$log" ]]; then mv "$log" "${log%.log}.$(date -r "$log" +%Y%m%d-%H%M%S).log"; fi
  # shellcheck disable=SC2086  # benchmark.sh's command line: one word an argument, none with a space
  $cmd >"$log" 2>&1 &
  RUNNING[$!]="$cmd"
  echo "$(date +%H:%M) started $(basename "$log" .log)"
  if [[ ${#RUNNING[@]} -ge 2 ]]; then
    wait -n || true
    sync_complete
  fi
done
echo "$(date +%H:%M) all runs complete"
