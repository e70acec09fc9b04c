#!/usr/bin/env bash
# The daemon benchmarks of BENCHMARKS.md ("Daemon in the loop"): `hikctl bench` on the full
# default stack at 1 kHz, at 1 kHz with a busy load, and at 100 Hz, each for DURATION seconds
# (default 60), and the TALOS upper body of ../shared at 1 kHz, with the machine's facts. Reports in target/bench/<case>/ (bench.json,
# summary.txt, latency-histogram.svg, hikd-report.json).
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-60}
cargo build --release -q --bins
echo "machine: $(nproc) CPUs, $(uname -sr), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "preempt: $(uname -v | grep -o 'PREEMPT[_A-Z]*' | head -1)"
echo "rustc: $(rustc --version)"
cases=("1000 1khz" "1000 1khz-load --load" "100 100hz")
if [ -d ../shared/robots/talos-upper-body ]; then
  cases+=("1000 talos-1khz --robot-model talos --shared ../shared")
else
  echo "SKIPPED the TALOS case: ../shared is absent"
fi
for case in "${cases[@]}"; do
  set -- $case
  rate=$1 name=$2
  shift 2
  echo
  target/release/hikctl bench --rate "$rate" --duration "$duration" --out "target/bench/$name" "$@" 2>/dev/null
done
