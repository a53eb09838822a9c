#!/usr/bin/env bash
# GPU check: builds the cuda preset against your Kokkos 4.x with CUDA, runs the test suite and the
# benchmarks, and writes one results table.
#
#   Kokkos_ROOT=/path/to/kokkos-4-cuda bash perf/gpu-check.sh [--preset cuda|hip] [--skip-build] [--skip-tests]
#                                                           [--quick] [--dry-run]
#
# Steps: bash scripts/build.sh PRESET, ctest --preset PRESET, bash perf/run.sh build/PRESET. The table
# (GPU, driver, Kokkos, commit, test outcome, and the benchmark summary of perf/run.sh) goes to
# build/PRESET/perf-results/gpu-check.txt and to stdout. Kokkos_ROOT must be a Kokkos 4.x install with CUDA
# (or HIP for --preset hip) and Serial, with Kokkos Kernels in the same prefix (or KokkosKernels_ROOT).
#   --skip-build  use the existing build/PRESET      --skip-tests  do not run ctest
#   --quick       brief benchmarks (perf/run.sh --quick)
#   --dry-run     check the environment and print the commands without running them
# Exit status: 0 if the build, the tests and the benchmarks all succeeded, 1 otherwise, 2 bad arguments or
# environment.
set -euo pipefail

say() { printf '[gpu-check] %s\n' "$*" >&2; }
die() { printf '[gpu-check] error: %s\n' "$*" >&2; exit 2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

preset=cuda
skip_build=0
skip_tests=0
quick=0
dry_run=0
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,16p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --preset) [ $# -ge 2 ] || die "--preset needs a value (cuda or hip)"; preset="$2"; shift ;;
    --preset=*) preset="${1#--preset=}" ;;
    --skip-build) skip_build=1 ;;
    --skip-tests) skip_tests=1 ;;
    --quick) quick=1 ;;
    --dry-run) dry_run=1 ;;
    *) die "unknown argument '$1' (see bash perf/gpu-check.sh --help)" ;;
  esac
  shift
done
case "$preset" in
  cuda) gpu=CUDA ;;
  hip) gpu=HIP ;;
  *) die "unknown preset '$preset' (allowed: cuda, hip)" ;;
esac

# ---- Environment ----
[ -n "${Kokkos_ROOT:-}" ] || die "Kokkos_ROOT is not set: point it at your Kokkos 4.x install with $gpu (and Kokkos \
Kernels), e.g. Kokkos_ROOT=\$HOME/kokkos-4-$preset bash perf/gpu-check.sh"
[ -d "$Kokkos_ROOT" ] || die "Kokkos_ROOT=$Kokkos_ROOT is not a directory"
cfgdir=""
for d in "$Kokkos_ROOT/lib/cmake/Kokkos" "$Kokkos_ROOT/lib64/cmake/Kokkos"; do
  [ -f "$d/KokkosConfig.cmake" ] && { cfgdir="$d"; break; }
done
[ -n "$cfgdir" ] || die "no KokkosConfig.cmake under $Kokkos_ROOT/lib/cmake/Kokkos or lib64/cmake/Kokkos: is Kokkos_ROOT a Kokkos install prefix?"
kversion=$(sed -n 's/^set(PACKAGE_VERSION "\([0-9][0-9.]*\)").*/\1/p' "$cfgdir/KokkosConfigVersion.cmake" 2>/dev/null | head -n1)
case "$kversion" in
  4.*|5.*) ;;
  "") say "warning: cannot read the Kokkos version from $cfgdir/KokkosConfigVersion.cmake" ;;
  *) die "Kokkos_ROOT holds Kokkos $kversion; the $preset preset needs Kokkos 4.x (Kokkos 3.4 cannot build with current $gpu)" ;;
esac
devices=$(grep -ih '^ *set *( *Kokkos_DEVICES' "$cfgdir"/*.cmake 2>/dev/null | head -n1 || true)
if [ -n "$devices" ]; then
  case "$(printf '%s' "$devices" | tr '[:lower:]' '[:upper:]')" in
    *"$gpu"*) ;;
    *) die "the Kokkos in $Kokkos_ROOT was built without $gpu ($devices)" ;;
  esac
else
  say "warning: cannot read Kokkos_DEVICES from $cfgdir"
fi
if [ "$preset" = cuda ]; then
  [ -x "$Kokkos_ROOT/bin/nvcc_wrapper" ] || die "$Kokkos_ROOT/bin/nvcc_wrapper not found: is Kokkos_ROOT a Kokkos install built with CUDA?"
  if command -v nvidia-smi >/dev/null; then
    gpu_info=$(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null | head -n1 || true)
  else
    gpu_info=""
  fi
  [ -n "$gpu_info" ] || say "warning: nvidia-smi finds no GPU: the tests and benchmarks will fail at Kokkos initialisation"
else
  command -v hipcc >/dev/null || die "hipcc is not on PATH (add ROCm's bin directory, e.g. /opt/rocm/bin)"
  gpu_info=$(rocm-smi --showproductname 2>/dev/null | grep -m1 -i 'card series' | sed 's/.*: *//' || true)
  [ -n "$gpu_info" ] || say "warning: rocm-smi finds no GPU: the tests and benchmarks will fail at Kokkos initialisation"
fi
say "preset $preset, Kokkos ${kversion:-?} from $Kokkos_ROOT, GPU: ${gpu_info:-none found}"

bdir="build/$preset"
out="$bdir/perf-results"
run_args=("$bdir")
[ "$quick" = 1 ] && run_args+=(--quick)
steps=()
[ "$skip_build" = 1 ] || steps+=("bash scripts/build.sh $preset")
[ "$skip_tests" = 1 ] || steps+=("ctest --preset $preset")
steps+=("bash perf/run.sh ${run_args[*]}")
if [ "$dry_run" = 1 ]; then
  say "dry run: would run, from $root:"
  printf '  %s\n' "${steps[@]}"
  say "and write $out/gpu-check.txt"
  exit 0
fi

# ---- Build, tests, benchmarks ----
build_status="skipped"
if [ "$skip_build" = 0 ]; then
  say "building: bash scripts/build.sh $preset"
  if bash scripts/build.sh "$preset"; then build_status="ok"; else
    say "build failed"
    exit 1
  fi
fi
[ -x "$bdir/perf/bench_step" ] || { say "$bdir/perf/bench_step not found: build first (drop --skip-build)"; exit 1; }
mkdir -p "$out"

test_status="skipped"
if [ "$skip_tests" = 0 ]; then
  say "tests: ctest --preset $preset"
  if ctest --preset "$preset" 2>&1 | tee "$out/ctest.txt"; then test_status="passed"; else test_status="FAILED (see $out/ctest.txt)"; fi
fi

say "benchmarks: bash perf/run.sh ${run_args[*]}"
bench_status="ok"
bash perf/run.sh "${run_args[@]}" || bench_status="FAILED"

# ---- Table ----
{
  echo "sphshear GPU check ($preset), $(date -u '+%Y-%m-%d %H:%M:%S UTC')"
  echo "  commit:     $(git rev-parse --short HEAD 2>/dev/null || echo unknown)$(git diff --quiet HEAD 2>/dev/null || echo ' (with local changes)')"
  echo "  GPU:        ${gpu_info:-none found}"
  echo "  Kokkos:     ${kversion:-?} from $Kokkos_ROOT"
  echo "  host:       $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | sed 's/.*: //'), nproc $(nproc)"
  echo "  build:      $build_status"
  echo "  tests:      $test_status"
  echo "  benchmarks: $bench_status"
  if [ -f "$out/summary.txt" ] && [ "$bench_status" = ok ]; then
    cat "$out/summary.txt"
  fi
} | tee "$out/gpu-check.txt"
say "written: $out/gpu-check.txt"
case "$test_status:$bench_status" in
  passed:ok|skipped:ok) exit 0 ;;
  *) exit 1 ;;
esac
