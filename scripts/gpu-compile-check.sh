#!/usr/bin/env bash
# Compile check for GPUs on a machine without one: builds every target of the project (library, sphshear,
# tests, benchmarks) for CUDA and for HIP, so that device code which a GPU compiler rejects is found here.
# It runs nothing.
#
#   bash scripts/gpu-compile-check.sh [--backend cuda|hip|all] [--jobs N] [--resources]
#
# Each backend compiles against a Kokkos 3.4.1 that `scripts/setup.sh --gpu-compile BACKEND` builds once
# from Debian's trilinos source and caches: with CUDA for sm_75 (adapted to CUDA 12-13) and the machine's
# nvcc, or with HIP for gfx908 and Debian's hipcc (ROCm 5.2, which setup.sh installs as root). The builds go
# to build/cuda-compile and build/hip-compile with the `cuda` and `hip` presets' settings. Kokkos 4.x
# differs from 3.4.1 in places, so this does not replace a build against Kokkos 4.x (perf/gpu-check.sh),
# but the compilers' rules for device code (extended lambdas, host-only calls in kernels) are the same.
#   --backend    which to check (default all: HIP, and CUDA where nvcc is installed)
#   --resources  then compiles src/ensemble.cpp (the engine's kernels) once more for CUDA with nvcc's
#                --resource-usage and prints, per kernel, the most registers, stack bytes and spill bytes
#                of its instantiations for sm_75 (about a minute)
# Exit status: 0 if everything compiled and linked, 1 if not, 2 for bad arguments or a missing compiler.
set -euo pipefail

say() { printf '[gpu-compile] %s\n' "$*" >&2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

jobs="${SPHSHEAR_JOBS:-$(nproc 2>/dev/null || echo 2)}"
backend=all
resources=0
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,19p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --backend) [ $# -ge 2 ] || { say "error: --backend needs a value (cuda, hip or all)"; exit 2; }; backend="$2"; shift ;;
    --backend=*) backend="${1#--backend=}" ;;
    --resources) resources=1 ;;
    --jobs) [ $# -ge 2 ] || { say "error: --jobs needs a value"; exit 2; }; jobs="$2"; shift ;;
    --jobs=*) jobs="${1#--jobs=}" ;;
    *) say "error: unknown argument '$1' (allowed: --backend cuda|hip|all, --jobs N, --resources)"; exit 2 ;;
  esac
  shift
done
case "$jobs" in ''|*[!0-9]*|0) say "error: --jobs must be a positive integer, got '$jobs'"; exit 2 ;; esac
case "$backend" in cuda|hip|all) ;; *) say "error: --backend must be cuda, hip or all, got '$backend'"; exit 2 ;; esac

if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH="/usr/local/cuda/bin:$PATH"; fi
backends=""
case "$backend" in
  all)
    backends=hip
    if command -v nvcc >/dev/null; then backends="cuda hip"; else say "no nvcc on PATH nor in /usr/local/cuda/bin: CUDA not checked"; fi
    ;;
  cuda)
    command -v nvcc >/dev/null || { say "error: no nvcc on PATH nor in /usr/local/cuda/bin"; exit 2; }
    backends=cuda
    ;;
  hip) backends=hip ;;
esac
if [ "$resources" = 1 ] && [ "${backends#cuda}" = "$backends" ]; then
  say "error: --resources reads nvcc's report, so it needs the CUDA backend"; exit 2
fi

# compile BACKEND: configure its preset against the compile-check Kokkos and build every target.
compile() {
  local b=$1 start out kroot bdir status errors warnings elapsed
  start=$(date +%s)
  out=$(bash scripts/setup.sh --gpu-compile "$b" --jobs "$jobs") || { say "FAILED: scripts/setup.sh --gpu-compile $b"; return 1; }
  kroot="${out##*$'\n'}"
  [ -f "$kroot/lib/cmake/Kokkos/KokkosConfig.cmake" ] || { say "error: scripts/setup.sh reported '$kroot', which holds no Kokkos"; return 1; }
  bdir="build/$b-compile"
  mkdir -p "$bdir"
  say "$b: configuring the $b preset in $bdir against $kroot"
  if ! Kokkos_ROOT="$kroot" cmake --preset "$b" -B "$bdir" >"$bdir/configure.log" 2>&1; then
    cat "$bdir/configure.log" >&2
    say "FAILED: $b: configure (log: $bdir/configure.log)"
    return 1
  fi
  say "$b: compiling every target with $jobs jobs (log: $bdir/build.log)"
  status=0
  cmake --build "$bdir" -j "$jobs" -- -k 0 >"$bdir/build.log" 2>&1 || status=$?
  # hipcc prints a Python traceback of rocm_agent_enumerator when the machine has no AMD GPU: not ours.
  errors=$(grep -c -E ': error|error:' "$bdir/build.log" || true)
  warnings=$(grep -c -E 'warning' "$bdir/build.log" || true)
  elapsed=$(( $(date +%s) - start ))
  if [ "$status" -ne 0 ]; then
    grep -E -A 3 ': error|error:' "$bdir/build.log" | head -n 60 >&2
    say "FAILED: $b: $errors error lines (log: $bdir/build.log), after $elapsed s"
    return 1
  fi
  if [ "$warnings" -gt 0 ]; then grep -E -A 3 'warning' "$bdir/build.log" | head -n 40 >&2; fi
  say "$b: compiled and linked in $elapsed s, $warnings warning lines; nothing was run"
}

failed=""
for b in $backends; do compile "$b" || failed="$failed $b"; done
if [ -n "$failed" ]; then say "FAILED:$failed"; exit 1; fi
[ "$resources" = 1 ] || exit 0

bdir=build/cuda-compile
# The compile command of src/ensemble.cpp, with nvcc's resource report and the object to a scratch file.
obj=CMakeFiles/sphshear_core.dir/src/ensemble.cpp.o
cmd=$(cd "$bdir" && ninja -t commands "$obj" | tail -n 1)
case "$cmd" in *nvcc_wrapper*) ;; *) say "error: no nvcc_wrapper command for $obj in $bdir"; exit 1 ;; esac
cmd=$(printf '%s' "$cmd" | sed -e 's# -MD -MT [^ ]* -MF [^ ]*##' -e "s# -o $obj# -o resources.o#" -e 's# -arch=# --resource-usage -arch=#')
say "compiling src/ensemble.cpp with --resource-usage (log: $bdir/resources.log)"
(cd "$bdir" && eval "$cmd") >"$bdir/resources.log" 2>&1 || { tail -n 20 "$bdir/resources.log" >&2; say "FAILED: the resource build"; exit 1; }
rm -f "$bdir/resources.o"
python3 - "$bdir/resources.log" <<'PYEOF'
import collections, re, subprocess, sys
entries, current, frame = [], None, ""
for line in open(sys.argv[1]):
    m = re.search(r"Compiling entry function '([^']+)'", line)
    if m:
        current = m.group(1)
    elif current and "stack frame" in line:
        frame = line
    elif current and "Used" in line and "registers" in line:
        nums = lambda pat, text: int(m.group(1)) if (m := re.search(pat, text)) else 0
        entries.append((current, nums(r"Used (\d+) registers", line), nums(r"(\d+) bytes stack frame", frame),
                        nums(r"(\d+) bytes spill stores", frame) + nums(r"(\d+) bytes spill loads", frame)))
        current, frame = None, ""
names = subprocess.run(["c++filt"], input="\n".join(e[0] for e in entries), capture_output=True, text=True).stdout.split("\n")
kernels = collections.defaultdict(list)
for (mangled, regs, stack, spill), name in zip(entries, names):
    m = re.search(r"sph::(?:detail::)?(\w+)[<(]", name)
    kernels[m.group(1) if m else "(Kokkos internal)"].append((regs, stack, spill))
print(f"{'kernel (sm_75, src/ensemble.cpp)':36s} {'instances':>9s} {'registers':>9s} {'stack B':>8s} {'spill B':>8s}")
for name, v in sorted(kernels.items(), key=lambda kv: -max(x[0] for x in kv[1])):
    print(f"{name:36s} {len(v):9d} {max(x[0] for x in v):9d} {max(x[1] for x in v):8d} {max(x[2] for x in v):8d}")
PYEOF
