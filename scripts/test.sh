#!/usr/bin/env bash
# The test command of hik (README.md): every test of the workspace, in debug and in release.
# Zero-allocation tests must hold in both builds; shared-data tests skip with a visible message
# when ../shared is absent. Ends with one summary line over both runs.
set -euo pipefail
cd "$(dirname "$0")/.."
log=$(mktemp)
trap 'rm -f "$log"' EXIT
echo "== tests, debug build"
cargo test --workspace 2>&1 | tee -a "$log"
echo "== tests, release build (profile ci-release)"
cargo test --workspace --profile ci-release 2>&1 | tee -a "$log"
passed=$(awk '/^test result: /{for(i=1;i<=NF;i++) if($(i+1) ~ /^passed;/) s+=$i} END{print s+0}' "$log")
failed=$(awk '/^test result: /{for(i=1;i<=NF;i++) if($(i+1) ~ /^failed;/) s+=$i} END{print s+0}' "$log")
skipped=$(grep -c '^SKIPPED' "$log" || true)
echo
echo "total: ${passed} passed, ${failed} failed, ${skipped} skipped"
