#!/usr/bin/env bash
# Our dynamics beside Pinocchio's, in one run, on the same core and the same models.
# Needs Pinocchio's benchmark built as in ../shared/anchors/pinocchio/README.md (PINBENCH
# points at that folder, with pin_bench_lib, pin_bench_native and models/ from its dumps).
# usage: tools/pinocchio/side_by_side.sh [CALLS=10000] [REPS=7]
set -euo pipefail
cd "$(dirname "$0")/../.."
CALLS=${1:-10000}; REPS=${2:-7}
PINBENCH=${PINBENCH:-/tmp/pinbench}
CPU=${BENCH_CPU:-1}
OUT=${OUT:-target/side_by_side}
mkdir -p "$OUT" "$PINBENCH/models"
cargo build --release -q -p tools
wbc=target/release/wbc
# tag | URDF (ours) | hand frame
models=(
  "humanoid24|controller/robots/humanoid24.urdf|r_palm"
  "g1_29dof|controller/tests/fixtures/urdf/g1_29dof.urdf|left_rubber_hand"
  "talos_full_v2|controller/tests/fixtures/urdf/talos_full_v2.urdf|gripper_left_base_link"
)
for m in "${models[@]}"; do
  IFS='|' read -r tag urdf hand <<<"$m"
  dump="$PINBENCH/models/$tag.txt"
  if [ ! -f "$dump" ]; then
    # Pinocchio's parser needs a free-flyer model dump; the lib build writes it from the URDF.
    "$PINBENCH/pin_bench_lib" "$PWD/$urdf" "$hand" --dump "$dump" --calls 10 --reps 1 --only NONE >/dev/null
  fi
  taskset -c "$CPU" "$PINBENCH/pin_bench_native" "$dump" "$hand" --reps "$REPS" --calls "$CALLS" --tag "$tag" > "$OUT/pin_$tag.txt"
  taskset -c "$CPU" "$wbc" model bench --urdf "$urdf" --floating --frame "$hand" --calls "$CALLS" --reps "$REPS" \
    --pinocchio "$OUT/pin_$tag.txt" | tee "$OUT/ours_$tag.txt"
  echo
done
