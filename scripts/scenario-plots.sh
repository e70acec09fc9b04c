#!/usr/bin/env bash
# Regenerate docs/scenarios/: run every scenario of config/scenarios/ with `hikd simulate`
# (release build) and keep the summary and the plots the docs show (the CSVs stay in the
# temporary directory; `hikd simulate SCENARIO --out DIR` writes them all).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p hik-daemon --bin hikd
# HIK_SCENARIO_OUT=DIR keeps every run's CSVs and plots there (for tables of figures).
if [[ -n ${HIK_SCENARIO_OUT:-} ]]; then
  out=$HIK_SCENARIO_OUT
  mkdir -p "$out"
else
  out=$(mktemp -d)
  trap 'rm -rf "$out"' EXIT
fi
docs=docs/scenarios
mkdir -p "$docs"
: > "$docs/summary.txt"
for f in config/scenarios/*.toml; do
  name=$(basename "$f" .toml)
  # The Panda example runs on ../shared's Panda (config/examples/panda.toml): skip without it.
  if [[ $name == *panda* && ! -d ../shared/robots/erd/robots/panda_description ]]; then
    echo "SKIPPED $f: ../shared/robots/erd (the Panda) is absent" >&2
    continue
  fi
  target/release/hikd simulate "$f" --out "$out/$name" | tee -a "$docs/summary.txt"
done
cp "$out/1-moving-arm-static-obstacle/run0-distance.svg" "$docs/1-distance.svg"
cp "$out/1-moving-arm-static-obstacle/run0-task-error.svg" "$docs/1-task-error.svg"
cp "$out/1-moving-arm-static-obstacle/run0-joint-velocity.svg" "$docs/1-joint-velocity.svg"
cp "$out/2-static-arm-moving-obstacle/run2-distance.svg" "$docs/2-distance-0.5.svg"
cp "$out/2-static-arm-moving-obstacle/run5-distance.svg" "$docs/2-distance-4.svg"
cp "$out/3-self-collision/run0-distance.svg" "$docs/3-distance.svg"
cp "$out/4-inversion-of-hierarchy/run0-task-error.svg" "$docs/4-task-error.svg"
cp "$out/4-inversion-of-hierarchy/run1-task-error.svg" "$docs/4-task-error-without-left.svg"
cp "$out/gain-study/gain-study.svg" "$docs/gain-study.svg"
# Issue 14's classes: run0 is the 100 Hz run of each.
cp "$out/5-hands-same-point/run0-distance.svg" "$docs/5-distance-100hz.svg"
cp "$out/5-hands-same-point/run0-joint-velocity.svg" "$docs/5-joint-velocity-100hz.svg"
cp "$out/6-hands-same-point-two-levels/run0-distance.svg" "$docs/6-distance-100hz.svg"
cp "$out/7-hand-pressed-into-body/run0-joint-velocity.svg" "$docs/7-joint-velocity-100hz.svg"
cp "$out/8-held-hand-lower-task/run0-task-error.svg" "$docs/8-task-error-100hz.svg"
cp "$out/9-forearm-along-torso/run0-distance.svg" "$docs/9-distance-100hz.svg"
cp "$out/10-sensing/run0-distance.svg" "$docs/10-distance-100hz.svg"
sed -i 's/  wrote .*//; /^$/d' "$docs/summary.txt"
echo "docs/scenarios regenerated"
