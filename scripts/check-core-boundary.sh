#!/usr/bin/env bash
# The numeric core (daemon library modules model, collision, solver, tasks, control) never
# touches IPC, real-time system calls or thread scheduling (STYLE.md habit 2). Fails on a hit.
set -euo pipefail
cd "$(dirname "$0")/.."
dirs=()
for d in model collision solver tasks control; do
  [ -d "daemon/src/$d" ] && dirs+=("daemon/src/$d")
done
[ -f daemon/src/lib.rs ] || { echo "daemon/src/lib.rs missing"; exit 1; }
if grep -rnE 'iceoryx2|crate::ipc|crate::rt|libc::|thread_priority' "${dirs[@]}"; then
  echo "core/IPC boundary violated (see the lines above)"
  exit 1
fi
echo "core/IPC boundary: ${dirs[*]} clean"
