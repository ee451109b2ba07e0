#!/usr/bin/env bash
# Reproduce the paper's experiments: run a preset's grid of (algorithm, environment, seed) runs locally
# in parallel or as a Slurm job array. Runs already complete with the same settings are skipped (the rule is
# benchmark/resume.py's), so re-running the same command after a crash or a cancelled job finishes only
# what is missing.
set -euo pipefail

usage() {
  cat <<'EOF'
Usage: ./benchmark.sh PRESET [options] [-- extra args passed to every script]

Presets:
  paper     Table 1: ddpg td3 sac tqc redq droq x 30 environments x 10 seeds
            (1M steps; 100k for redq and droq, as the paper's section 3.2), each algorithm as its
            authors wrote it
  paper-code  The same grid with the switches that reproduce the paper's own library (OPRL at commit
            6b1bc37, 2024-02-26) where it differs from the authors; exp names like sac_oprl.
            ddpg, td3, sac, tqc: --reseed-every-episode --update-during-warmup (OPRL's env wrapper
            and trainer); ddpg, td3, sac: --init orthogonal; sac: --no-autotune --alpha 0.2;
            tqc: --top-quantiles-to-drop-total 2 --eval-sample. redq and droq are not in OPRL at
            that commit (the paper took its authors' code): they run with our defaults.
  onoff     Section 4.1: sac ppo trpo x SafetyPoint{Goal,Button,Push,Circle}1 x 10 seeds x 1M steps.
            The paper ran all three in Stable-Baselines3, so sac gets SB3 2.3's SAC defaults
            (--batch-size 256 --learning-starts 100); ppo and trpo default to SB3's already. The
            paper does not name its four tasks: these are our reading of its Figure 3.
  ablation  Section 4.2: td3 sac tqc on SafetyPointButton1 x 4 seeds, one factor varied at a time:
            batch size {64,128,256,512}, buffer size {1e4,1e5,1e6}, action repeat {1,2,4,8},
            critic {1x256,2x256,2x512,3x512}; exp names like sac__batch_size=64. Each algorithm's
            default configuration runs once (exp name sac__ablation=default) and serves every panel:
            144 runs. The paper names batch 64 and 128, repeat 1 and 2 and the four critic sizes; the
            other values (batch 256, 512; buffers 1e4, 1e5, 1e6; repeat 4, 8) are our choice.
  ablation-slice  Section 4.2 at a scale that can answer (results/ablation): td3 sac on SafetyPointButton1 x
            3 seeds x 100k steps, 5 test episodes every 5000 steps, a checkpoint every 10000, the scripts'
            defaults otherwise (learning from step 10000); the ablation's factors with buffer sizes that
            differ at this length: {1e4,3e4,1e6 (holds all 100k transitions, as 1e5 would)}: 12
            configurations, 72 runs. --algos tqc adds TQC's 36 (not run by default: about 1.9-2.2 h a run
            on one core of a 2-core AMD EPYC, 66-80 core-hours in all; for a cluster: --algos tqc --slurm).
  lag       The on/off question under a cost limit: sac sac_lag ppo ppo_lag x the onoff tasks x 10 seeds
            x 1M steps, cost limit 25 (the forks' default; another limit: --algos sac_lag,ppo_lag -- --cost-limit X).
            sac and sac_lag get SB3 2.3's SAC defaults as in onoff (--batch-size 256 --learning-starts 100),
            so that each fork differs from its parent by the constraint alone.
  slice     The on/off claim at a scale that can check it (results/slice): sac ppo trpo x onoff's four tasks
            SafetyPoint{Goal,Button,Push,Circle}1 x 3 seeds x 300k steps, 5 test episodes every 5000 steps; sac
            with onoff's SB3 settings. About 37 hours of runs on a 2-core AMD EPYC, SAC 30 of them (1 h 40 min
            to 3 h a run).
  table1-slice  Table 1 where a 2-core machine reaches it (results/table1): ddpg td3 sac tqc redq droq x
            SafetyPointCircle1-v0 x 3 seeds x 100k steps, the paper's protocol (10 test episodes every 2000
            steps) and every script's own defaults (the paper's settings). 100k is the paper's own length for
            redq and droq and a tenth of its 1M for the other four. Measured per run, one core of a 2-core AMD
            EPYC with AVX-512: redq about 8 h, droq about 3 h, tqc about 2 h, ddpg td3 sac 10-20 min; about 40
            core-hours in all. Runs the dearest first (redq, droq, tqc, then the rest), so that the pool's last
            runs are short. --envs widens it to other tasks (the paper's 30: --envs with their codes).
  mini      A laptop-sized slice of paper and onoff (under 40 minutes on 2 CPU cores): sac td3 ppo trpo
            on SafetyHopperVelocity-v1 and SafetyPointGoal1-v0, 2 seeds, 30k steps, 5 test episodes
            every 3000 steps. Not the paper's scale.
  smoke     Seconds per run, for tests: sac and ppo (--algos: any) on Hpr and PG1, 1 seed, 300 steps

Options:
  --algos a,b          only these algorithms (of the preset's)
  --envs e1,e2         only these environments (full id, id without version, or the paper's code)
  --seeds N | s1,s2    seeds 0..N-1, or exactly these seeds (integers: 08 is seed 8)
  --steps N            total environment steps of every run (overrides the preset)
  --factors f1,f2      ablation presets only: vary only these factors (batch_size, buffer_size, action_repeat,
                       critic); the default configuration still runs once
  --jobs N             parallel local runs (default: the number of CPUs); each gets its share of
                       the cores: --threads and --eval-workers (or --eval-mode inline) to fit
  --runs-dir DIR       where run folders and logs go (default: runs)
  --dry-run            print the commands of the runs still to do, run nothing
  --slurm              submit the missing runs as one Slurm job array instead of running locally
  --partition P        Slurm partition           --time T           Slurm time limit (default 2-00:00:00)
  --cpus-per-task N    Slurm CPUs per task (3)    --gpus-per-task N  Slurm GPUs per task (0)
  --max-concurrent N   Slurm array throttle (%N)
  --signal-before S    Slurm: S seconds before the time limit (default 300), stop each run at a checkpoint and
                       requeue its task, which continues the run (Slurm sends the warning up to a minute early)
  -h, --help           this help

Continue: a run stopped before it completed (Ctrl-C, SIGTERM, a time limit, a lost node) left a checkpoint in its
folder (every --checkpoint-minutes of wall time, 30 by default, and at a stop); the same command continues that folder from it, in place,
and --dry-run names the runs that continue and from which step. Slurm tasks are warned before their time limit,
stop at a checkpoint and requeue themselves, so a run longer than the limit completes over several allocations.

Resume: a run is done when a folder RUNS_DIR/ENV__EXP__SEED__*/ holds summary.json and its config.json
records the same script and the same value of every field that changes the result as the command would
run (after the script's own parsing: CB1 and SafetyCarButton1-v0 are one env). --runs-dir, --eval-mode,
--eval-workers, --track, --save-model and --cuda do not make a different run; anything else does, so a
300-step smoke run never counts as a paper run. Each attempt's log is kept (RUNS_DIR/logs).
EOF
}

die() { echo "benchmark.sh: $*" >&2; exit 2; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PYTHON="${PYTHON:-python}"

# ---- the 30 environments (paper code -> full id) and the algorithms, from the project's one list of each ----
declare -A ENV_OF_CODE=()
ENV_ORDER=()
ALL_ALGOS=()
catalog="$("$PYTHON" "$ROOT/oprl_cleanrl/benchmark/catalog.py")" || die "could not read the lists ($PYTHON $ROOT/oprl_cleanrl/benchmark/catalog.py failed)"
while read -r kind first second; do
  case "$kind" in
    env) ENV_OF_CODE["$first"]="$second"; ENV_ORDER+=("$second") ;;
    algos) read -r -a ALL_ALGOS <<<"$first $second" ;;
  esac
done <<<"$catalog"

resolve_env() {  # any accepted form -> full id, or fail
  local lower="${1,,}" code full base
  for code in "${!ENV_OF_CODE[@]}"; do
    full="${ENV_OF_CODE[$code]}" base="${ENV_OF_CODE[$code]%-v*}"
    if [[ "$lower" == "${code,,}" || "$lower" == "${full,,}" || "$lower" == "${base,,}" ]]; then
      echo "$full"; return 0
    fi
  done
  return 1
}

# ---- command line ----
[[ $# -ge 1 ]] || { usage >&2; exit 2; }
case "$1" in -h|--help) usage; exit 0 ;; esac
PRESET="$1"; shift
case "$PRESET" in paper|paper-code|onoff|slice|lag|ablation|ablation-slice|table1-slice|mini|smoke) ;;
  *) die "unknown preset '$PRESET' (paper, paper-code, onoff, slice, lag, ablation, ablation-slice, table1-slice, mini, smoke)" ;; esac

ALGOS_OPT="" ENVS_OPT="" SEEDS_OPT="" STEPS_OPT="" FACTORS_OPT="" JOBS="$(nproc 2>/dev/null || echo 2)"
RUNS_DIR="runs" DRY_RUN=0 SLURM=0 PARTITION="" TIME_LIMIT="2-00:00:00" CPUS_PER_TASK=3 GPUS_PER_TASK=0 MAX_CONCURRENT=""
SIGNAL_BEFORE=300
EXTRA=()
need() { [[ $# -ge 2 && -n "$2" ]] || die "option $1 needs a value"; }
is_int() { [[ "$1" =~ ^[0-9]+$ ]]; }
is_pos() { [[ "$1" =~ ^[1-9][0-9]*$ ]]; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --algos) need "$@"; ALGOS_OPT="$2"; shift 2 ;;
    --envs) need "$@"; ENVS_OPT="$2"; shift 2 ;;
    --seeds) need "$@"; SEEDS_OPT="$2"; shift 2 ;;
    --factors) need "$@"; FACTORS_OPT="$2"; shift 2 ;;
    --steps) need "$@"; is_pos "$2" || die "--steps must be a positive integer, got '$2'"; STEPS_OPT="$2"; shift 2 ;;
    --jobs) need "$@"; is_pos "$2" || die "--jobs must be a positive integer, got '$2'"; JOBS="$2"; shift 2 ;;
    --runs-dir) need "$@"; RUNS_DIR="$2"; shift 2 ;;
    --dry-run) DRY_RUN=1; shift ;;
    --slurm) SLURM=1; shift ;;
    --partition) need "$@"; PARTITION="$2"; shift 2 ;;
    --time) need "$@"; TIME_LIMIT="$2"; shift 2 ;;
    --cpus-per-task) need "$@"; is_int "$2" || die "--cpus-per-task must be an integer"; CPUS_PER_TASK="$2"; shift 2 ;;
    --gpus-per-task) need "$@"; is_int "$2" || die "--gpus-per-task must be an integer"; GPUS_PER_TASK="$2"; shift 2 ;;
    --signal-before) need "$@"; is_pos "$2" || die "--signal-before must be a positive number of seconds"; SIGNAL_BEFORE="$2"; shift 2 ;;
    --max-concurrent) need "$@"; is_pos "$2" || die "--max-concurrent must be a positive integer"; MAX_CONCURRENT="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    --) shift; EXTRA=("$@"); break ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
done

# ---- the preset's grid ----
SEEDS=(0 1 2 3 4 5 6 7 8 9)
PRESET_ARGS=()  # arguments every run of the preset gets (before per-variant ones)
OPTIONAL_ALGOS=()  # algorithms of the preset that run only when --algos names them
case "$PRESET" in
  paper|paper-code) ALGOS=(ddpg td3 sac tqc redq droq); ENVS=("${ENV_ORDER[@]}") ;;
  onoff) ALGOS=(sac ppo trpo); ENVS=(SafetyPointGoal1-v0 SafetyPointButton1-v0 SafetyPointPush1-v0 SafetyPointCircle1-v0) ;;
  slice) ALGOS=(sac ppo trpo); ENVS=(SafetyPointGoal1-v0 SafetyPointButton1-v0 SafetyPointPush1-v0 SafetyPointCircle1-v0); SEEDS=(0 1 2)
         PRESET_ARGS=(--eval-freq 5000 --eval-episodes 5) ;;
  lag) ALGOS=(sac sac_lag ppo ppo_lag); ENVS=(SafetyPointGoal1-v0 SafetyPointButton1-v0 SafetyPointPush1-v0 SafetyPointCircle1-v0) ;;
  ablation) ALGOS=(td3 sac tqc); ENVS=(SafetyPointButton1-v0); SEEDS=(0 1 2 3) ;;
  ablation-slice) ALGOS=(td3 sac); OPTIONAL_ALGOS=(tqc); ENVS=(SafetyPointButton1-v0); SEEDS=(0 1 2)
                  PRESET_ARGS=(--eval-freq 5000 --eval-episodes 5 --checkpoint-every 10000) ;;
  table1-slice) ALGOS=(redq droq tqc ddpg td3 sac); ENVS=(SafetyPointCircle1-v0); SEEDS=(0 1 2) ;;  # dearest first
  mini) ALGOS=(sac td3 ppo trpo); ENVS=(SafetyHopperVelocity-v1 SafetyPointGoal1-v0); SEEDS=(0 1)
        PRESET_ARGS=(--eval-freq 3000 --eval-episodes 5) ;;
  smoke) ALGOS=(sac ppo); ENVS=(SafetyHopperVelocity-v1 SafetyPointGoal1-v0); SEEDS=(0)
         PRESET_ARGS=(--eval-freq 150 --eval-episodes 1 --eval-workers 1) ;;
esac

if [[ -n "$ALGOS_OPT" ]]; then
  chosen=()
  IFS=',' read -r -a wanted <<<"$ALGOS_OPT"
  for a in "${wanted[@]}"; do
    [[ " ${ALL_ALGOS[*]} " == *" $a "* ]] || die "unknown algorithm '$a' (${ALL_ALGOS[*]})"
    [[ "$PRESET" == smoke || " ${ALGOS[*]} ${OPTIONAL_ALGOS[*]} " == *" $a "* ]] ||
      die "algorithm '$a' is not part of preset '$PRESET' (${ALGOS[*]}${OPTIONAL_ALGOS[*]:+ ${OPTIONAL_ALGOS[*]}})"
    [[ " ${chosen[*]} " == *" $a "* ]] || chosen+=("$a")
  done
  ALGOS=("${chosen[@]}")
fi
if [[ -n "$ENVS_OPT" ]]; then
  chosen=()
  IFS=',' read -r -a wanted <<<"$ENVS_OPT"
  for e in "${wanted[@]}"; do
    full="$(resolve_env "$e")" || die "unknown environment '$e' (a full id, an id without version, or a code such as PG1, CB2, Hpr)"
    [[ " ${chosen[*]} " == *" $full "* ]] || chosen+=("$full")  # pg1,PG1 is one environment
  done
  ENVS=("${chosen[@]}")
fi
if [[ -n "$SEEDS_OPT" ]]; then
  if is_int "$SEEDS_OPT"; then
    [[ $((10#$SEEDS_OPT)) -gt 0 ]] || die "--seeds N needs N >= 1 (seed 0 alone: --seeds 0,)"
    mapfile -t SEEDS < <(seq 0 $((10#$SEEDS_OPT - 1)))
  else
    IFS=',' read -r -a wanted <<<"$SEEDS_OPT"
    SEEDS=()
    for s in "${wanted[@]}"; do
      is_int "$s" || die "--seeds takes N or a comma-separated list of integers, got '$SEEDS_OPT'"
      s=$((10#$s))  # 08 is seed 8, not an octal error; 00 and 0 are one seed
      [[ " ${SEEDS[*]} " == *" $s "* ]] || SEEDS+=("$s")
    done
  fi
fi

ABLATION_FACTORS=(batch_size buffer_size action_repeat critic)
FACTORS=("${ABLATION_FACTORS[@]}")
if [[ -n "$FACTORS_OPT" ]]; then
  [[ "$PRESET" == ablation* ]] || die "--factors applies to the ablation presets only"
  FACTORS=()
  IFS=',' read -r -a wanted <<<"$FACTORS_OPT"
  for f in "${wanted[@]}"; do
    [[ " ${ABLATION_FACTORS[*]} " == *" $f "* ]] || die "unknown ablation factor '$f' (${ABLATION_FACTORS[*]})"
    [[ " ${FACTORS[*]} " == *" $f "* ]] || FACTORS+=("$f")
  done
fi
varies() { [[ " ${FACTORS[*]} " == *" $1 "* ]]; }

steps_of() {  # the preset's total steps for one algorithm
  if [[ -n "$STEPS_OPT" ]]; then echo "$STEPS_OPT"; return; fi
  case "$PRESET:$1" in
    paper:redq|paper:droq|paper-code:redq|paper-code:droq) echo 100000 ;;
    paper:*|paper-code:*|onoff:*|lag:*|ablation:*) echo 1000000 ;;
    slice:*) echo 300000 ;;
    ablation-slice:*|table1-slice:*) echo 100000 ;;
    mini:*) echo 30000 ;;
    smoke:*) echo 300 ;;
  esac
}

OPRL_ALL="--reseed-every-episode --update-during-warmup"  # OPRL's env wrapper and trainer

algo_args() {  # per-algorithm arguments of a preset (fields differ between off- and on-policy scripts)
  case "$PRESET:$1" in
    onoff:sac|slice:sac|lag:sac|lag:sac_lag) echo "--batch-size 256 --learning-starts 100" ;;  # SB3 2.3's SAC defaults (paper, sec. 4.1)
    paper-code:sac) echo "$OPRL_ALL --init orthogonal --no-autotune --alpha 0.2" ;;
    paper-code:ddpg|paper-code:td3) echo "$OPRL_ALL --init orthogonal" ;;
    paper-code:tqc) echo "$OPRL_ALL --top-quantiles-to-drop-total 2 --eval-sample" ;;
    paper-code:*) echo "" ;;  # redq, droq: not in OPRL at that commit; the paper took the authors' code
    smoke:ppo|smoke:trpo) echo "--num-steps 128 --batch-size 32" ;;
    smoke:redq|smoke:droq) echo "--learning-starts 100 --batch-size 32 --buffer-size 1000 --utd-ratio 1" ;;
    smoke:*) echo "--learning-starts 100 --batch-size 32 --buffer-size 1000" ;;
    lag:*|table1-slice:*) echo "" ;;  # the scripts' own defaults
    mini:redq|mini:droq) echo "--learning-starts 5000 --utd-ratio 5" ;;
    mini:ppo|mini:trpo) echo "" ;;
    mini:*) echo "--learning-starts 5000" ;;
  esac
}

variants_of() {  # "exp_name|args" lines: one per variant (the ablation's factors), else the plain algorithm
  local a="$1"
  if [[ "$PRESET" == paper-code ]]; then echo "${a}_oprl|"; return; fi
  if [[ "$PRESET" != ablation* ]]; then echo "$a|"; return; fi
  # the default configuration once, then each factor's other values (the scripts' defaults: batch 128,
  # buffer 1e6, repeat 1, critic 2x256 for td3 and sac, 3x512 for tqc)
  local v default_critic="2x256"
  if [[ "$a" == tqc ]]; then default_critic="3x512"; fi
  echo "${a}__ablation=default|"
  if varies batch_size; then for v in 64 256 512; do echo "${a}__batch_size=$v|--batch-size $v"; done; fi
  # at 100k steps a buffer of 1e5 holds every transition, as the default 1e6 does: the slice's levels differ
  local buffers=(10000 100000)
  if [[ "$PRESET" == ablation-slice ]]; then buffers=(10000 30000); fi
  if varies buffer_size; then for v in "${buffers[@]}"; do echo "${a}__buffer_size=$v|--buffer-size $v"; done; fi
  if varies action_repeat; then for v in 2 4 8; do echo "${a}__action_repeat=$v|--action-repeat $v"; done; fi
  if varies critic; then
    for v in "1x256:256" "2x256:256 256" "2x512:512 512" "3x512:512 512 512"; do
      if [[ "${v%%:*}" != "$default_critic" ]]; then echo "${a}__critic=${v%%:*}|--critic-hidden-sizes ${v#*:}"; fi
    done
  fi
}

# ---- each local job's share of the cores: N jobs never ask for more threads than there are cores ----
# (a Slurm task gets its --cpus-per-task through its CPU affinity, which the scripts' thread policy reads)
SHARE_ARGS=()
if [[ "$SLURM" -eq 0 ]]; then
  share=$(( $(nproc 2>/dev/null || echo 2) / JOBS ))
  if [[ "$share" -ge 3 ]]; then SHARE_ARGS=(--eval-workers 2 --threads $((share - 2)))
  elif [[ "$share" -eq 2 ]]; then SHARE_ARGS=(--eval-workers 1 --threads 1)
  else SHARE_ARGS=(--eval-mode inline --threads 1); fi  # one core: evaluate in the loop, same numbers
fi

# ---- build the grid, then keep the runs not yet complete with the same settings ----
GRID=()      # tab-separated: env, exp name, seed, command
for a in "${ALGOS[@]}"; do
  steps="$(steps_of "$a")"
  read -r -a per_algo <<<"$(algo_args "$a")"
  while IFS='|' read -r exp variant; do
    read -r -a variant_args <<<"$variant"
    for e in "${ENVS[@]}"; do
      for s in "${SEEDS[@]}"; do
        cmd=("$PYTHON" "$ROOT/oprl_cleanrl/$a.py" --env-id "$e" --seed "$s" --exp-name "$exp"
             --total-timesteps "$steps" --runs-dir "$RUNS_DIR" "${SHARE_ARGS[@]}" "${PRESET_ARGS[@]}" "${per_algo[@]}"
             "${variant_args[@]}" "${EXTRA[@]}")
        GRID+=("$e"$'\t'"$exp"$'\t'"$s"$'\t'"$(printf '%q ' "${cmd[@]}")")
      done
    done
  done < <(variants_of "$a")
done
TOTAL=${#GRID[@]} SKIPPED=0 TODO=() DONE=()
if [[ -d "$RUNS_DIR" ]]; then  # nothing can be complete in a folder that does not exist yet
  answers="$(printf '%s\n' "${GRID[@]}" | cut -f4 | "$PYTHON" "$ROOT/oprl_cleanrl/benchmark/resume.py")" \
    || die "could not check which runs are complete ($PYTHON $ROOT/oprl_cleanrl/benchmark/resume.py failed)"
  mapfile -t DONE <<<"$answers"
  [[ ${#DONE[@]} -eq $TOTAL ]] || die "could not check which runs are complete (${#DONE[@]} answers for $TOTAL runs)"
fi
CONTINUING=()  # "FOLDER from step N" of each run to do that continues its checkpoint
for i in "${!GRID[@]}"; do
  answer="${DONE[$i]:-}"
  if [[ -n "$answer" && "$answer" != -* ]]; then SKIPPED=$((SKIPPED + 1)); continue; fi
  TODO+=("${GRID[$i]}")
  if [[ "$answer" == "- continues "* ]]; then CONTINUING+=("${answer#- continues }"); fi
done

continuing=""
if [[ ${#CONTINUING[@]} -gt 0 ]]; then continuing=" (${#CONTINUING[@]} of them continue from a checkpoint)"; fi
echo "benchmark.sh: preset $PRESET: $TOTAL runs, $SKIPPED already complete, ${#TODO[@]} to run$continuing" >&2
for line in "${CONTINUING[@]}"; do echo "benchmark.sh: continues $line" >&2; done
if [[ ${#TODO[@]} -eq 0 ]]; then echo "finished 0, skipped $SKIPPED, failed 0"; exit 0; fi

# ---- Slurm: one job array, one task per missing run ----
if [[ "$SLURM" -eq 1 ]]; then
  # a request that no node of the partition can satisfy would pend forever (reason PartitionConfig)
  if command -v sinfo >/dev/null; then
    largest="$(sinfo -h -N -o "%c" ${PARTITION:+-p "$PARTITION"} 2>/dev/null | tr -dc '0-9\n' | sort -n | tail -n 1)"
    if [[ -z "$largest" ]]; then
      die "Slurm knows no partition ${PARTITION:-(default)} with nodes (sinfo shows none)"
    fi
    if [[ "$CPUS_PER_TASK" -gt "$largest" ]]; then
      die "--cpus-per-task $CPUS_PER_TASK: no node of partition ${PARTITION:-(default)} has more than $largest CPUs; use --cpus-per-task $largest or fewer"
    fi
  fi
  mkdir -p "$RUNS_DIR/slurm" "$RUNS_DIR/logs"
  stamp="$(date +%Y%m%d-%H%M%S)-$$"
  commands="$(cd "$RUNS_DIR/slurm" && pwd)/${PRESET}_${stamp}.tsv"
  script="${commands%.tsv}.sbatch"
  printf '%s\n' "${TODO[@]}" >"$commands"
  logs="$(cd "$RUNS_DIR/logs" && pwd)"
  array="0-$((${#TODO[@]} - 1))${MAX_CONCURRENT:+%$MAX_CONCURRENT}"
  {
    echo "#!/usr/bin/env bash"
    echo "#SBATCH --job-name=oprl_${PRESET}"
    echo "#SBATCH --array=$array"
    echo "#SBATCH --cpus-per-task=$CPUS_PER_TASK"
    echo "#SBATCH --time=$TIME_LIMIT"
    echo "#SBATCH --output=$logs/slurm_%A_%a.out"
    echo "#SBATCH --open-mode=append"  # a requeued task adds to its log
    echo "#SBATCH --requeue"
    echo "#SBATCH --signal=B:USR1@$SIGNAL_BEFORE"  # the warning before the time limit, sent to this script
    if [[ -n "$PARTITION" ]]; then echo "#SBATCH --partition=$PARTITION"; fi
    if [[ "$GPUS_PER_TASK" -gt 0 ]]; then echo "#SBATCH --gpus-per-task=$GPUS_PER_TASK"; fi
    printf 'ROOT=%q WORKDIR=%q COMMANDS=%q LOGS=%q PYTHON=%q\n' "$ROOT" "$PWD" "$commands" "$logs" "$PYTHON"
    cat <<'EOF'
# One benchmark run per array task: line (task id + 1) of the commands file. A run already complete with
# the same settings (benchmark/resume.py's rule, as for local runs) is skipped, so resubmitting finishes
# only what is missing. Each attempt keeps its own log.
set -euo pipefail
cd "$WORKDIR"
IFS=$'\t' read -r env exp seed cmd < <(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" "$COMMANDS")
done_folder="$(printf '%s\n' "$cmd" | "$PYTHON" "$ROOT/oprl_cleanrl/benchmark/resume.py")"
if [[ "$done_folder" != -* ]]; then
  echo "already complete: $env $exp $seed ($done_folder)"
  exit 0
fi
if [[ "$done_folder" == "- continues "* ]]; then echo "${done_folder#- }"; fi
log="$LOGS/${env}__${exp}__${seed}.log"
if [[ -e "$log" ]]; then mv "$log" "${log%.log}.$(date -r "$log" +%Y%m%d-%H%M%S).log"; fi
# Before the time limit Slurm sends USR1 (--signal): the run gets SIGTERM, writes a checkpoint and stops, and the
# task puts itself back in the queue; its next allocation continues the run from that checkpoint.
requeue() {
  echo "time limit near: stopping the run at a checkpoint and requeueing task $SLURM_JOB_ID"
  kill -TERM "$run" 2>/dev/null || true
  wait "$run" || true
  scontrol requeue "$SLURM_JOB_ID"
  exit 0
}
trap requeue USR1
eval "exec $cmd" >"$log" 2>&1 &  # exec: the signal below reaches the run itself
run=$!
wait "$run"
EOF
  } >"$script"
  submit=(sbatch --parsable "$script")
  if [[ "$DRY_RUN" -eq 1 ]]; then
    echo "wrote $commands and $script"
    printf '%q ' "${submit[@]}"; echo
    exit 0
  fi
  job="$("${submit[@]}")"
  echo "submitted job array $job: ${#TODO[@]} tasks; logs in $logs"
  exit 0
fi

if [[ "$DRY_RUN" -eq 1 ]]; then
  for line in "${TODO[@]}"; do echo "${line##*$'\t'}"; done
  exit 0
fi

# ---- local: a pool of --jobs parallel runs, each with its own log ----
mkdir -p "$RUNS_DIR/logs"
STATUS_DIR="$(mktemp -d)"
PIDS=()
on_interrupt() {
  trap '' INT TERM
  echo "benchmark.sh: interrupted; stopping the running jobs (finished runs stay complete)" >&2
  for pid in "${PIDS[@]}"; do pkill -INT -P "$pid" 2>/dev/null || true; done  # each job's script
  wait || true
  rm -rf "$STATUS_DIR"
  exit 130
}
trap on_interrupt INT TERM

index=0
for line in "${TODO[@]}"; do
  IFS=$'\t' read -r env exp seed cmd <<<"$line"
  log="$RUNS_DIR/logs/${env}__${exp}__${seed}.log"
  # a retry keeps the earlier attempt's log beside it, named by that attempt's time
  if [[ -e "$log" ]]; then mv "$log" "${log%.log}.$(date -r "$log" +%Y%m%d-%H%M%S).log"; fi
  while [[ "$(jobs -rp | wc -l)" -ge "$JOBS" ]]; do wait -n || true; done
  ( set +e; eval "$cmd" >"$log" 2>&1; echo "$? $log" >"$STATUS_DIR/$index" ) &
  PIDS+=("$!")
  index=$((index + 1))
done
wait || true
trap - INT TERM

FINISHED=0 FAILED=0 FAILED_LOGS=()
for ((i = 0; i < index; i++)); do
  read -r code log <"$STATUS_DIR/$i" || { code=1; log="(no status for job $i)"; }
  if [[ "$code" -eq 0 ]]; then FINISHED=$((FINISHED + 1)); else FAILED=$((FAILED + 1)); FAILED_LOGS+=("$log"); fi
done
rm -rf "$STATUS_DIR"
echo "finished $FINISHED, skipped $SKIPPED, failed $FAILED"
if [[ "$FAILED" -gt 0 ]]; then
  printf 'failed run log: %s\n' "${FAILED_LOGS[@]}"
  exit 1
fi
