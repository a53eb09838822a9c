#!/usr/bin/env bash
# GPU check: everything a GPU node's first check needs, in one command. Builds a Kokkos 4.x with the GPU
# backend from a source tree when no Kokkos_ROOT is given, builds the cuda (or hip) preset, runs the test suite
# and the benchmarks, and writes one table of the measured figures beside the expected ones
# (docs/performance.md, "Expected on one NVIDIA H100").
#
#   bash perf/gpu-check.sh [--preset cuda|hip] [--kokkos-source DIR [--kokkos-kernels-source DIR]] [--arch NAME]
#                          [--skip-build] [--skip-tests] [--quick] [--dry-run]
#   Kokkos_ROOT=/path/to/kokkos-4-cuda bash perf/gpu-check.sh ...
#
# Kokkos: Kokkos_ROOT when set (a Kokkos 4.x install with CUDA, or HIP for --preset hip, and Serial, with
# Kokkos Kernels in the same prefix); otherwise `scripts/setup.sh --kokkos-source DIR --backend PRESET`
# builds one from the source trees given (cached: a second check reuses it), for the GPU that nvidia-smi
# reports (or --arch). Nothing is downloaded: the trees must be on the machine (a release archive unpacked
# or a git checkout), and the Debian packages must be installed already where there is no network.
# Steps: bash scripts/build.sh PRESET; the test suite (ctest's unit tests, run as parallel GoogleTest shards
# of their own temporary directories); bash perf/run.sh build/PRESET; and bench_step with the three cases of
# the expectations: the 1000-particle run, an ensemble of 27 x 3 = 81 such members, and a 1e6-particle cell.
# Output in build/PRESET/perf-results/: gpu-check.txt (the table), ctest.txt, gpu-step.json, and run.sh's
# files. Budget: about 10 minutes on a 16-core node with one GPU (a Kokkos build adds 3-6 minutes once).
#   --skip-build  use the existing build/PRESET      --skip-tests  do not run the tests
#   --quick       brief benchmarks (perf/run.sh --quick, short bench_step)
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
ksrc=""
kksrc=""
arch=""
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,25p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --preset) [ $# -ge 2 ] || die "--preset needs a value (cuda or hip)"; preset="$2"; shift ;;
    --preset=*) preset="${1#--preset=}" ;;
    --kokkos-source) [ $# -ge 2 ] || die "--kokkos-source needs a directory"; ksrc="$2"; shift ;;
    --kokkos-kernels-source) [ $# -ge 2 ] || die "--kokkos-kernels-source needs a directory"; kksrc="$2"; shift ;;
    --arch) [ $# -ge 2 ] || die "--arch needs a Kokkos architecture name"; arch="$2"; shift ;;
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
jobs="${SPHSHEAR_JOBS:-$(nproc 2>/dev/null || echo 2)}"

# ---- The GPU and its compiler ----
if [ "$preset" = cuda ]; then
  if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH="/usr/local/cuda/bin:$PATH"; fi
  if ! command -v nvcc >/dev/null; then
    for d in /usr/local/cuda-*/bin; do [ -x "$d/nvcc" ] && { export PATH="$d:$PATH"; break; }; done
  fi
  command -v nvcc >/dev/null || die "nvcc is not on PATH, nor in /usr/local/cuda*/bin: load or install the CUDA toolkit"
  compiler="nvcc $(nvcc --version | sed -n 's/.*release \([0-9][0-9.]*\).*/\1/p')"
  gpu_info=""
  if command -v nvidia-smi >/dev/null; then
    gpu_info=$(nvidia-smi --query-gpu=name,driver_version,memory.total,compute_cap --format=csv,noheader 2>/dev/null | head -n1 || true)
  fi
else
  command -v hipcc >/dev/null || die "hipcc is not on PATH (add ROCm's bin directory, e.g. /opt/rocm/bin)"
  compiler="hipcc $(hipcc --version 2>/dev/null | sed -n 's/^HIP version: *//p' | head -n 1)"
  gpu_info=$(rocm-smi --showproductname 2>/dev/null | grep -m1 -i 'card series' | sed 's/.*: *//' || true)
fi
[ -n "$gpu_info" ] || say "warning: no GPU found (nvidia-smi/rocm-smi): the build goes on, the tests and benchmarks will fail at Kokkos initialisation"

# ---- Kokkos ----
steps=()
if [ -z "${Kokkos_ROOT:-}" ]; then
  [ -n "$ksrc" ] || die "give a Kokkos 4.x: Kokkos_ROOT=/path/to/install (with $gpu), or --kokkos-source DIR, a Kokkos \
source tree (with Kokkos Kernels beside it or --kokkos-kernels-source DIR) that scripts/setup.sh builds"
  [ -d "$ksrc" ] || die "--kokkos-source $ksrc is not a directory"
  setup=(bash scripts/setup.sh --kokkos-source "$ksrc" --backend "$preset" --jobs "$jobs")
  [ -n "$kksrc" ] && setup+=(--kokkos-kernels-source "$kksrc")
  [ -n "$arch" ] && setup+=(--arch "$arch")
  if [ "$dry_run" = 1 ]; then
    steps+=("${setup[*]}")
    Kokkos_ROOT="(the prefix that setup.sh prints)"
  else
    say "building Kokkos from $ksrc: ${setup[*]}"
    out=$("${setup[@]}") || { say "FAILED: ${setup[*]}"; exit 1; }
    Kokkos_ROOT="${out##*$'\n'}"
  fi
  export Kokkos_ROOT
fi
kversion="?"
if [ "$dry_run" = 0 ] || [ -d "$Kokkos_ROOT" ]; then
  [ -d "$Kokkos_ROOT" ] || die "Kokkos_ROOT=$Kokkos_ROOT is not a directory"
  cfgdir=""
  for d in "$Kokkos_ROOT/lib/cmake/Kokkos" "$Kokkos_ROOT/lib64/cmake/Kokkos"; do
    [ -f "$d/KokkosConfig.cmake" ] && { cfgdir="$d"; break; }
  done
  [ -n "$cfgdir" ] || die "no KokkosConfig.cmake under $Kokkos_ROOT/lib/cmake/Kokkos or lib64/cmake/Kokkos: is Kokkos_ROOT a Kokkos install prefix?"
  kversion=$(sed -n 's/^set(PACKAGE_VERSION "\([0-9][0-9.]*\)").*/\1/p' "$cfgdir/KokkosConfigVersion.cmake" 2>/dev/null | head -n1)
  case "$kversion" in
    4.*|5.*) ;;
    "") say "warning: cannot read the Kokkos version from $cfgdir/KokkosConfigVersion.cmake"; kversion="?" ;;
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
  fi
fi
say "preset $preset, Kokkos $kversion from $Kokkos_ROOT, $compiler, GPU: ${gpu_info:-none found}"

bdir="build/$preset"
out="$bdir/perf-results"
run_args=("$bdir")
step_args=(--n-per-side 10,100 --ensemble 1,81 --json "$out/gpu-step.json")
if [ "$quick" = 1 ]; then
  run_args+=(--quick)
  step_args=(--quick --n-per-side 10 --ensemble 1,81 --json "$out/gpu-step.json")
fi
shards=$(( jobs / 2 ))
[ "$shards" -ge 1 ] || shards=1
[ "$shards" -le 8 ] || shards=8
[ "$skip_build" = 1 ] || steps+=("bash scripts/build.sh $preset")
[ "$skip_tests" = 1 ] || steps+=("$bdir/tests/sphshear_tests --gtest_filter=-LongPhysics.* in $shards shards at once")
steps+=("bash perf/run.sh ${run_args[*]}" "$bdir/perf/bench_step ${step_args[*]}")
if [ "$dry_run" = 1 ]; then
  say "dry run: would run, from $root:"
  printf '  %s\n' "${steps[@]}"
  say "and write $out/gpu-check.txt"
  exit 0
fi

# ---- Build, tests, benchmarks ----
t_start=$(date +%s)
build_status="skipped"
if [ "$skip_build" = 0 ]; then
  say "building: bash scripts/build.sh $preset"
  if bash scripts/build.sh "$preset"; then build_status="ok ($(( $(date +%s) - t_start )) s)"; else
    say "build failed"
    exit 1
  fi
fi
[ -x "$bdir/perf/bench_step" ] || { say "$bdir/perf/bench_step not found: build first (drop --skip-build)"; exit 1; }
mkdir -p "$out"

test_status="skipped"
if [ "$skip_tests" = 0 ]; then
  # The unit tests of ctest's default labels, as GoogleTest shards at once (each in a temporary directory of
  # its own): the suite is mostly host work that one process would run on one core.
  say "tests: $shards shards of $bdir/tests/sphshear_tests"
  t0=$(date +%s)
  pids=()
  for s in $(seq 0 $(( shards - 1 ))); do
    mkdir -p "$bdir/tests/tmp-gpu-shard$s"
    GTEST_TOTAL_SHARDS=$shards GTEST_SHARD_INDEX=$s TMPDIR="$root/$bdir/tests/tmp-gpu-shard$s" \
      OMP_PROC_BIND=false GOMP_SPINCOUNT=1000 \
      "$bdir/tests/sphshear_tests" --kokkos-threads=1 '--gtest_filter=-LongPhysics.*' >"$out/ctest.shard$s.txt" 2>&1 &
    pids+=($!)
  done
  failed=0
  for p in "${pids[@]}"; do wait "$p" || failed=$((failed + 1)); done
  cat "$out"/ctest.shard*.txt > "$out/ctest.txt"
  passed=$(grep -h '^\[  PASSED  \]' "$out"/ctest.shard*.txt | sed 's/[^0-9]*\([0-9]*\).*/\1/' | awk '{ n += $1 } END { print n + 0 }')
  if [ "$failed" = 0 ]; then
    test_status="passed ($passed tests, $(( $(date +%s) - t0 )) s)"
  else
    test_status="FAILED in $failed of $shards shards: $(grep -h '^\[  FAILED  \] [A-Za-z]' "$out"/ctest.shard*.txt | sed 's/^\[  FAILED  \] //; s/ (.*//' | sort -u | tr '\n' ' ')(see $out/ctest.txt)"
  fi
  say "tests: $test_status"
fi

say "benchmarks: bash perf/run.sh ${run_args[*]}"
bench_status="ok"
bash perf/run.sh "${run_args[@]}" >"$out/run-sh.txt" 2>&1 || bench_status="FAILED (perf/run.sh, see $out/run-sh.txt)"
say "benchmarks: $bdir/perf/bench_step ${step_args[*]}"
"$bdir/perf/bench_step" "${step_args[@]}" >"$out/gpu-step.txt" 2>&1 || bench_status="FAILED (bench_step, see $out/gpu-step.txt)"

# ---- Table ----
{
  echo "sphshear GPU check ($preset), $(date -u '+%Y-%m-%d %H:%M:%S UTC'), $(( $(date +%s) - t_start )) s"
  echo "  commit:     $(git rev-parse --short HEAD 2>/dev/null || echo unknown)$(git diff --quiet HEAD 2>/dev/null || echo ' (with local changes)')"
  echo "  GPU:        ${gpu_info:-none found}"
  echo "  compiler:   $compiler"
  echo "  Kokkos:     $kversion from $Kokkos_ROOT"
  echo "  host:       $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | sed 's/.*: //'), nproc $(nproc)"
  echo "  build:      $build_status"
  echo "  tests:      $test_status"
  echo "  benchmarks: $bench_status"
  if [ -f "$out/gpu-step.json" ]; then
    python3 - "$out/gpu-step.json" <<'PY' || echo "  (the benchmark table could not be read from gpu-step.json)"
import json, sys
d = json.load(open(sys.argv[1]))
cases = {c["n_particles"]: c for c in d.get("cases", []) if c.get("skin", 0.3) != 0}
ens = {e["members"]: e for e in d.get("ensemble", [])}
# Expected on one H100 (docs/performance.md, "Expected on one NVIDIA H100"), and the targets of the speed issue.
rows = []
c = cases.get(1000)
rows.append(("1000-particle run, steps/s", c and c["steps_per_second"], "3e4-5e4", ">= 1e5"))
e = ens.get(81)
rows.append(("ensemble 27 x 3 of N = 1000, member-steps/s", e and e["member_steps_per_second"], "8e5-1.6e6", "-"))
c = cases.get(1000000)
rows.append(("1e6-particle cell, particle-steps/s", c and c["particle_steps_per_second"], "1.4e9-2.5e9", ">= 2e9"))
print()
print(f"  {'benchmark':<46} {'measured':>12} {'expected':>13} {'target':>9}")
for name, v, exp, tgt in rows:
    print(f"  {name:<46} {('%.3g' % v) if v else '-':>12} {exp:>13} {tgt:>9}")
PY
  fi
  if [ -f "$out/summary.txt" ]; then
    echo
    cat "$out/summary.txt"
  fi
} | tee "$out/gpu-check.txt"
say "written: $out/gpu-check.txt"
case "$test_status:$bench_status" in
  passed*:ok|skipped:ok) exit 0 ;;
  *) exit 1 ;;
esac
