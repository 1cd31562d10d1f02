#!/usr/bin/env bash
# Regenerates the embedded default models (models/<env>, models/<env>-full, models/<env>-cls) from nothing:
# datagen -> encoder pre-training (MAE) -> feature cache -> predictor training (grouped, full, cls) ->
# export -> validation report -> model cards. Every stage is seeded; each stage's wall time goes into
# models/<env>/TRAINING.json and the model card. Stages resume when the script is rerun (checkpoints).
#
# Usage: bash scripts/make_default_models.sh [ENV ...]      (default: pointmaze wall)
# Env:   WORK=folder for datasets, runs and caches (default build/models-work; about 3 GB per env)
#        STEPS_ENCODER, STEPS_PREDICTOR, EPISODES override the sizes below (each model card states the
#        sizes its model was made with).
#        MODES="grouped full cls" picks the predictors to train (the grouped model is the default bundle).
#        VARIANT=layout (wall: reference) and POLICY=kind (random, walk, expert) pass to the datagen; the
#        work folder is then <env>-<variant>. EXPERT_NOISE and EXPERT_MAX_STEP set the scripted expert's
#        action noise and largest step (pusht; datagen --noise, --expert-max-step); the work folder then
#        ends in -noise<N>-step<S>. MODELS_OUT=folder receives the models (default models).
#        IMAGE_SIZE (default 64) and PATCH (default 8) set the frames' size in px and the encoder's patch
#        (IMAGE_SIZE / PATCH squared tokens per frame); other sizes use the work folder <env>...-px<S>p<P>.
#        PREDICTOR_DEPTH (default 3) and PREDICTOR_MLP (default 128) size the patch-token predictors; other
#        sizes train into run folders pred-<mode>-d<DEPTH>m<MLP> (beside the default ones).
#        CONTINUE_STEPS (default 15000): each predictor then trains this many more steps from its first
#        run's bundle (fresh AdamW, lr 5e-4 warmup + cosine; run folder pred-<mode>-cont); 0 ships the
#        first run.
#        EXTRA_DATA="POLICY:NOISE:EPISODES ..." adds datasets of the same env (the i-th with seed 10 x seed
#        + i; datagen --policy, --noise), cached ahead of the main one, whose last episodes stay the held-out
#        ones; the encoder still learns from the main dataset only. The cache and the runs then end in
#        -plus-<POLICY><NOISE>x<EPISODES>-...
#        DROPOUT, CHANGE_WEIGHT and VAL_FRACTION pass to the predictors' training (sparseplan-train
#        predictor --dropout, --change-weight, --val-fraction; validation uses the same split); the runs
#        then end in -dropout<D>, -cw<W>, -val<F>.
#        TRAIN_THREADS=N gives sparseplan-train N compute threads (torch's and OpenBLAS's; default: all
#        cores); 1 when runs share the 2 cores. A run reproduces bit for bit at the same thread count only
#        (the float sums split by thread); the shipped models were made with all cores of a 2-core machine.
# Time on 2 cores (AVX-512): datagen 2.5 min, encoder 6 min, cache 11 min, the grouped predictor 27 min at
# the default 10000 steps and 56 min more for its continued run (models/pointmaze's card), the full-attention
# one about 1.5x that, the CLS predictor a few minutes: ~4 h per env at the defaults.
set -euo pipefail
case "${1:-}" in -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;; esac
cd "$(dirname "$0")/.."

envs=("$@")
[ ${#envs[@]} -gt 0 ] || envs=(pointmaze wall)
work="${WORK:-build/models-work}"
bin=build/release
episodes="${EPISODES:-2000}"
steps_encoder="${STEPS_ENCODER:-2000}"
steps_predictor="${STEPS_PREDICTOR:-10000}"
continue_steps="${CONTINUE_STEPS:-15000}"
modes=(${MODES:-grouped full cls})
variant="${VARIANT:-}"
policy="${POLICY:-}"
models_out="${MODELS_OUT:-models}"
train=("$bin/train/sparseplan-train")
[ -z "${TRAIN_THREADS:-}" ] || train+=(--threads "$TRAIN_THREADS")
datagen_layout=()
[ -z "$variant" ] || datagen_layout+=(--variant "$variant")
[ -z "$policy" ] || datagen_layout+=(--policy "$policy")
expert_noise="${EXPERT_NOISE:-}"
expert_max_step="${EXPERT_MAX_STEP:-}"
expert_suffix=""
[ -z "$expert_noise" ] || { datagen_layout+=(--noise "$expert_noise"); expert_suffix+="-noise$expert_noise"; }
[ -z "$expert_max_step" ] || { datagen_layout+=(--expert-max-step "$expert_max_step"); expert_suffix+="-step$expert_max_step"; }
image_size="${IMAGE_SIZE:-64}"
patch="${PATCH:-8}"
frames_suffix=""
[ "$image_size-$patch" = "64-8" ] || frames_suffix="-px${image_size}p${patch}"
# Architecture (the defaults): 64 px frames, 8 px patches (P = 64 tokens), encoder E = 32 (4 blocks, 4 heads,
# MLP 128); predictor width D = 52, depth 3, 4 heads x 16, MLP 128: one MPC-CEM step (100 x 10 x 5) stays under
# 2 s.
encoder_arch=(--image-size "$image_size" --patch "$patch" --width 32 --depth 4 --heads 4 --mlp 128)
predictor_depth="${PREDICTOR_DEPTH:-3}"
predictor_mlp="${PREDICTOR_MLP:-128}"
predictor_arch=(--depth "$predictor_depth" --heads 4 --dim-head 16 --mlp "$predictor_mlp" --num-hist 3)
runs_suffix=""
[ "$predictor_depth-$predictor_mlp" = "3-128" ] || runs_suffix="-d${predictor_depth}m${predictor_mlp}"
extra_policy=(); extra_noise=(); extra_episodes=(); mix_suffix=""  # EXTRA_DATA, item by item
for item in ${EXTRA_DATA:-}; do
  IFS=: read -r x_policy x_noise x_episodes <<< "$item"
  [ -n "$x_policy" ] && [ -n "$x_noise" ] && [ -n "$x_episodes" ] || {
    echo "make_default_models: EXTRA_DATA item '$item' is not POLICY:NOISE:EPISODES" >&2; exit 2; }
  extra_policy+=("$x_policy"); extra_noise+=("$x_noise"); extra_episodes+=("$x_episodes")
  mix_suffix+="-$x_policy${x_noise}x$x_episodes"
done
[ -z "$mix_suffix" ] || mix_suffix="-plus$mix_suffix"
runs_suffix+="$mix_suffix"
train_knobs=()
[ -z "${DROPOUT:-}" ] || { train_knobs+=(--dropout "$DROPOUT"); runs_suffix+="-dropout$DROPOUT"; }
[ -z "${CHANGE_WEIGHT:-}" ] || { train_knobs+=(--change-weight "$CHANGE_WEIGHT"); runs_suffix+="-cw$CHANGE_WEIGHT"; }
val_split=()
[ -z "${VAL_FRACTION:-}" ] || { val_split+=(--val-fraction "$VAL_FRACTION"); runs_suffix+="-val$VAL_FRACTION"; }
# The settings this run was given, for the model card's command (it remakes these models).
settings=""
for knob in EPISODES STEPS_ENCODER STEPS_PREDICTOR CONTINUE_STEPS MODES VARIANT POLICY EXPERT_NOISE \
            EXPERT_MAX_STEP IMAGE_SIZE PATCH PREDICTOR_DEPTH PREDICTOR_MLP EXTRA_DATA DROPOUT CHANGE_WEIGHT \
            VAL_FRACTION TRAIN_THREADS; do
  value="${!knob:-}"
  [ -z "$value" ] || { [[ "$value" == *" "* ]] && settings+="$knob=\"$value\" " || settings+="$knob=$value "; }
done

if [ ! -x "$bin/train/sparseplan-train" ] || [ ! -x "$bin/sim/sparseplan-datagen" ] || \
   [ ! -x "$bin/bench/eval/sparseplan-eval" ]; then
  cmake --preset release >/dev/null
  cmake --build --preset release --target sparseplan-train sparseplan-datagen sparseplan-engine sparseplan-eval
fi
mkdir -p "$work"

now() { date +%s.%N; }
model_name() { if [ "$2" = grouped ]; then echo "$1"; else echo "$1-$2"; fi; }  # model_name ENV MODE
timed() {  # timed NAME command...: runs it, records seconds in $work/$env/times
  local name=$1; shift
  local t0; t0=$(now)
  "$@"
  awk -v a="$t0" -v b="$(now)" -v n="$name" 'BEGIN { printf "%s %.1f\n", n, b - a }' >> "$w/times"
}

for env in "${envs[@]}"; do
  case "$env" in
    pointmaze) seed=1; alpha=1.0 ;;
    wall) seed=2; alpha=1.0 ;;
    pusht) seed=3; alpha=1.0 ;;
    *) echo "make_default_models: unknown env '$env' (pointmaze, wall or pusht)" >&2; exit 2 ;;
  esac
  w="$work/$env${variant:+-$variant}$expert_suffix$frames_suffix"
  mkdir -p "$w"
  echo "== $env: datagen ($episodes episodes x 100 steps, $image_size px, seed $seed${variant:+, layout $variant}${policy:+, policy $policy}${expert_suffix:+, expert$expert_suffix})"
  timed datagen "$bin/sim/sparseplan-datagen" --env "$env" --out "$w/data" --episodes "$episodes" --steps 100 \
    --size "$image_size" --seed "$seed" "${datagen_layout[@]}" --quiet
  echo "== $env: encoder (MAE, $steps_encoder steps)"
  timed encoder "${train[@]}" encoder --data "$w/data" --out "$w/encoder" "${encoder_arch[@]}" \
    --steps "$steps_encoder" --seed "$seed"
  cache_data=()  # the extra datasets first, the main one last (its last episodes are the held-out ones)
  for j in "${!extra_policy[@]}"; do
    i=$((j + 1)); x_policy=${extra_policy[j]}; x_noise=${extra_noise[j]}; x_episodes=${extra_episodes[j]}
    x_dir="$w/extra$i-$x_policy${x_noise}x$x_episodes"
    echo "== $env: extra dataset $i ($x_episodes episodes, policy $x_policy, noise $x_noise, seed $((10 * seed + i)))"
    timed "datagen-${x_dir##*/}" "$bin/sim/sparseplan-datagen" --env "$env" --out "$x_dir" --episodes "$x_episodes" \
      --steps 100 --size "$image_size" --seed "$((10 * seed + i))" --policy "$x_policy" --noise "$x_noise" \
      ${expert_max_step:+--expert-max-step "$expert_max_step"} ${variant:+--variant "$variant"} --quiet
    cache_data+=(--data "$x_dir")
  done
  cache_data+=(--data "$w/data")
  cache="$w/cache$mix_suffix.safetensors"
  echo "== $env: feature cache"
  [ -s "$cache" ] || timed "cache$mix_suffix" "${train[@]}" cache "${cache_data[@]}" \
    --encoder "$w/encoder" --out "$cache"
  for mode in "${modes[@]}"; do
    name=$(model_name "$env" "$mode")
    echo "== $env: predictor $mode ($steps_predictor steps)"
    timed "predictor-$mode$runs_suffix" "${train[@]}" predictor --cache "$cache" \
      --encoder "$w/encoder" --out "$w/pred-$mode$runs_suffix" --mode "$mode" --name "$name" "${predictor_arch[@]}" \
      --alpha "$alpha" --steps "$steps_predictor" --lr 1e-3 --seed "$seed" --eval-every 1000 \
      "${train_knobs[@]}" "${val_split[@]}"
  done
  # Every mode trains on the same schedule, so the siblings compare with the grouped model step for step.
  if [ "$continue_steps" -gt 0 ]; then
    for mode in "${modes[@]}"; do
      echo "== $env: predictor $mode, continued ($continue_steps more steps)"
      timed "predictor-$mode-continued$runs_suffix" "${train[@]}" predictor --cache "$cache" \
        --encoder "$w/encoder" --out "$w/pred-$mode-cont$runs_suffix" --mode "$mode" \
        --name "$(model_name "$env" "$mode")" "${predictor_arch[@]}" --alpha "$alpha" --steps "$continue_steps" \
        --lr 5e-4 --seed "$((seed + 10))" --eval-every 1000 "${train_knobs[@]}" "${val_split[@]}" \
        --init "$w/pred-$mode$runs_suffix/bundle"
    done
  fi
  # The bundle each mode ships: its continued run when there is one.
  shipped() { if [ -s "$w/pred-$1-cont$runs_suffix/bundle/model.json" ]; then
                echo "$w/pred-$1-cont$runs_suffix/bundle"; else echo "$w/pred-$1$runs_suffix/bundle"; fi; }
  echo "== $env: validation"
  bundles=()  # every predictor trained so far (this run's or an earlier run's), for the card's comparison
  for mode in grouped full cls; do
    [ -s "$(shipped $mode)/model.json" ] && bundles+=(--bundle "$mode=$(shipped $mode)")
  done
  "${train[@]}" validate --cache "$cache" "${bundles[@]}" "${val_split[@]}" \
    --out "$w/validation$runs_suffix.json" | tee "$w/validation$runs_suffix.md"
  # The card's CEM step times are the grouped model's: measured when this run trains it (or none exist yet),
  # so a siblings-only run beside other work leaves an earlier quiet measurement alone.
  if [[ " ${modes[*]} " == *" grouped "* ]] || [ ! -s "$w/cem_full$runs_suffix.json" ] || \
     [ ! -s "$w/cem_half$runs_suffix.json" ]; then
    echo "== $env: MPC-CEM step time (median of 5; meaningful on a quiet machine only)"
    /usr/bin/python3 scripts/measure_cem_step.py "$bin/tools/sparseplan-engine" "$(shipped grouped)" 0 \
      "$w/cem_full$runs_suffix.json" 5
    /usr/bin/python3 scripts/measure_cem_step.py "$bin/tools/sparseplan-engine" "$(shipped grouped)" 0.5 \
      "$w/cem_half$runs_suffix.json" 5
  fi
  for mode in "${modes[@]}"; do
    name=$(model_name "$env" "$mode")
    rm -rf "${models_out:?}/$name"
    mkdir -p "$models_out/$name"
    cp "$(shipped $mode)/model.json" "$(shipped $mode)/weights.safetensors" "$models_out/$name/"
    echo "== $env: stopping threshold for $name (training frames)"
    "$bin/bench/eval/sparseplan-eval" calibrate --env "$env" --model "$models_out/$name" --data "$w/data"
  done
  /usr/bin/python3 scripts/write_model_card.py --env "$env" --work "$w" --models "$models_out" \
    --episodes "$episodes" --seed "$seed" --steps-encoder "$steps_encoder" --steps-predictor "$steps_predictor" \
    --continue-steps "$continue_steps" --runs-suffix="$runs_suffix" --mix-suffix="$mix_suffix" --settings "$settings"
done
du -ch "$models_out"/*/weights.safetensors | tail -1
