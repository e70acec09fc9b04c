#!/usr/bin/env bash
# The daemon library's layers (README, "Layout"): every module imports only the modules of the
# layers below it, so there is no upward import and no import cycle; the numeric core touches
# no IPC, no message types, no clock, no threads and no files. Fails on a hit.
#
#   rng, sync                          utilities (sync: the workspace's atomics)
#   model, limits                      the robot; what a drive can follow
#   solver; collision, tasks           HCOD; distances and damper rows; task rows
#   control                            one step: state -> rows -> solve -> command
#   wire                               message types <-> core types (no IPC, no clock)
#   setup                              configuration + URDF -> models and controller
#   offline                            hikd's off-line commands
#   fixtures                           unit-test fixtures (cfg(test))
# (The binary's rt and main sit on top and may use everything.)
#
# Test code (files named tests.rs, directories named tests, and a trailing
# `#[cfg(test)] mod tests { .. }`) is outside the layering: fixtures may load a robot
# through setup.
set -euo pipefail
cd "$(dirname "$0")/.."
src=daemon/src
[ -f "$src/lib.rs" ] || { echo "$src/lib.rs missing"; exit 1; }

declare -A allowed=(
  [rng]=""
  [sync]=""
  [model]="rng sync"
  [limits]="model rng sync"
  [solver]="rng sync"
  [collision]="model limits solver rng sync"
  [tasks]="model limits solver collision rng sync"
  [control]="model limits solver collision tasks rng sync"
  [wire]="model limits solver collision tasks control rng sync"
  [setup]="model limits solver collision tasks control wire rng sync"
  [offline]="model limits solver collision tasks control wire setup rng sync"
  [fixtures]="model limits solver collision tasks control wire setup offline rng sync"
)
core="model limits solver collision tasks control rng"
# What the core never names: IPC and the message types, real-time and OS calls, clocks,
# threads, files.
core_forbidden='iceoryx2|hik_shm_types|libc::|nix::|thread_priority|signal_hook|std::time|Instant::|SystemTime|std::thread|std::fs|std::net|std::process|std::env'
wire_forbidden='iceoryx2|libc::|nix::|thread_priority|std::time|Instant::|SystemTime|std::thread|std::net'

# The production lines of one module: comments and test code dropped, "file:line:text".
production() {
  local m=$1 files
  if [ -d "$src/$m" ]; then
    files=$(find "$src/$m" -name '*.rs' ! -name tests.rs ! -path '*/tests/*' | sort)
  else
    files="$src/$m.rs"
  fi
  for f in $files; do
    awk -v f="$f" '
      /^[[:space:]]*#\[cfg\(test\)\]/ { pending = 1; next }
      pending && /^[[:space:]]*mod [a-z_0-9]+[[:space:]]*\{/ { exit }
      pending && /^[[:space:]]*mod [a-z_0-9]+;/ { pending = 0; next }
      { pending = 0 }
      /^[[:space:]]*\/\// { next }
      { sub(/\/\/.*$/, ""); print f ":" NR ":" $0 }
    ' "$f"
  done
}

fail=0
for m in "${!allowed[@]}"; do
  [ -e "$src/$m" ] || [ -e "$src/$m.rs" ] || { echo "module $m in the table but not in $src"; fail=1; continue; }
  lines=$(production "$m")
  # A grouped `use crate::{..}` would hide its modules from the check: one path per module.
  if grep -E 'crate::\{' <<<"$lines"; then
    echo "  -> write one \`use crate::MODULE::..\` per module, so that this check sees it"
    fail=1
  fi
  # Every crate:: path names a module; each must be allowed (or the module itself).
  while IFS= read -r hit; do
    [ -n "$hit" ] || continue
    used=$(grep -oE 'crate::[a-z_0-9]+' <<<"${hit#*:*:}" | sed 's/crate:://' | sort -u)
    for u in $used; do
      if [ "$u" != "$m" ] && ! grep -qw "$u" <<<"${allowed[$m]}"; then
        echo "$hit"
        echo "  -> $m imports $u, which is not below it"
        fail=1
      fi
    done
  done < <(grep -E 'crate::' <<<"$lines" || true)
  if grep -qw "$m" <<<"$core"; then
    if grep -E "$core_forbidden" <<<"$lines"; then
      echo "  -> the core module $m names IPC, message types, a clock, threads or files"
      fail=1
    fi
  elif [ "$m" = wire ]; then
    if grep -E "$wire_forbidden" <<<"$lines"; then
      echo "  -> wire names IPC, a clock or threads"
      fail=1
    fi
  fi
done
# Every library module has a place in the table.
for m in $(sed -nE 's/^pub mod ([a-z_0-9]+);/\1/p; s/^mod ([a-z_0-9]+);/\1/p' "$src/lib.rs"); do
  [ -n "${allowed[$m]+x}" ] || { echo "library module $m has no layer in $0"; fail=1; }
done
if [ "$fail" != 0 ]; then
  echo "layer boundary violated (see the lines above)"
  exit 1
fi
echo "layers clean: no upward import in $src; the core ($core) names no IPC, message type, clock, thread or file"
