#!/usr/bin/env bash
# issue 54's runs: the slice preset's two new tasks (PointButton1, PointPush1), from a frozen copy of the code (a git
# worktree at 854e6da, the commit that added them to the preset) on the paper's stack; the same command continues
# stopped runs from their checkpoints (every 20,000 steps) and skips complete ones. Pause: kill -TERM the python
# processes (each writes its checkpoint), then the driver.
set -e
[ -d /work/slice_code ] || git -C /work/main worktree add --detach /work/slice_code 854e6da
[ -x /work/main/.venv/bin/python ] || { echo "make /work/main/.venv first (README's install line, Python 3.10)"; exit 1; }
cd /work/slice_code
export PYTHON=/work/main/.venv/bin/python
exec ./benchmark.sh slice --envs PB1,PP1 --algos ppo,trpo,sac --runs-dir /work/main/inflight/slice_runs --jobs 2 -- --checkpoint-every 20000
