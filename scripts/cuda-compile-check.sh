#!/usr/bin/env bash
# Compile check for CUDA on a machine with nvcc but no GPU: builds every target of the project (library,
# sphshear, tests, benchmarks) for CUDA, so that device code that a CUDA compiler rejects is found here,
# and runs nothing.
#
#   bash scripts/cuda-compile-check.sh [--jobs N]
#
# It compiles against kokkos-3.4.1-cuda-compile, which `scripts/setup.sh --cuda-compile` builds once from
# Debian's trilinos source and caches (Kokkos 3.4.1 with CUDA for sm_75 and Serial, adapted to CUDA 12-13
# for compiling only). The build goes to build/cuda-compile with the `cuda` preset's settings. Kokkos 4.x
# differs from 3.4.1 in places, so this does not replace a build against Kokkos 4.x (perf/gpu-check.sh),
# but nvcc's rules for device code (extended lambdas, host-only calls in kernels) are the same.
# Exit status: 0 if everything compiled and linked, 1 if not, 2 if the machine has no nvcc.
set -euo pipefail

say() { printf '[cuda-compile] %s\n' "$*" >&2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

jobs="${SPHSHEAR_JOBS:-$(nproc 2>/dev/null || echo 2)}"
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,13p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --jobs) [ $# -ge 2 ] || { say "error: --jobs needs a value"; exit 2; }; jobs="$2"; shift ;;
    --jobs=*) jobs="${1#--jobs=}" ;;
    *) say "error: unknown argument '$1' (allowed: --jobs N)"; exit 2 ;;
  esac
  shift
done
case "$jobs" in ''|*[!0-9]*|0) say "error: --jobs must be a positive integer, got '$jobs'"; exit 2 ;; esac

if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH="/usr/local/cuda/bin:$PATH"; fi
if ! command -v nvcc >/dev/null; then
  say "error: no nvcc on PATH nor in /usr/local/cuda/bin: nothing to check"
  exit 2
fi
say "$(nvcc --version | tail -n 1)"

start=$(date +%s)
out=$(bash scripts/setup.sh --cuda-compile --jobs "$jobs")
kroot="${out##*$'\n'}"
[ -x "$kroot/bin/nvcc_wrapper" ] || { say "error: scripts/setup.sh --cuda-compile reported '$kroot', which has no bin/nvcc_wrapper"; exit 1; }

bdir=build/cuda-compile
mkdir -p "$bdir"
say "configuring the cuda preset in $bdir against $kroot"
if ! Kokkos_ROOT="$kroot" cmake --preset cuda -B "$bdir" >"$bdir/configure.log" 2>&1; then
  cat "$bdir/configure.log" >&2
  say "FAILED: configure (log: $bdir/configure.log)"
  exit 1
fi
say "compiling every target with $jobs jobs (log: $bdir/build.log)"
status=0
cmake --build "$bdir" -j "$jobs" -- -k 0 >"$bdir/build.log" 2>&1 || status=$?
errors=$(grep -c -E ': error|error:' "$bdir/build.log" || true)
warnings=$(grep -c -E 'warning' "$bdir/build.log" || true)
elapsed=$(( $(date +%s) - start ))
if [ "$status" -ne 0 ]; then
  grep -E -A 3 ': error|error:' "$bdir/build.log" | head -n 60 >&2
  say "FAILED: $errors error lines (log: $bdir/build.log), after $elapsed s"
  exit 1
fi
if [ "$warnings" -gt 0 ]; then
  grep -E -A 3 'warning' "$bdir/build.log" | head -n 40 >&2
fi
say "compiled and linked for CUDA (sm_75) in $elapsed s, $warnings warning lines; nothing was run"
