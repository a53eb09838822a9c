#!/usr/bin/env bash
# Compile check for CUDA on a machine with nvcc but no GPU: builds every target of the project (library,
# sphshear, tests, benchmarks) for CUDA, so that device code that a CUDA compiler rejects is found here,
# and runs nothing.
#
#   bash scripts/cuda-compile-check.sh [--jobs N] [--resources]
#
# It compiles against kokkos-3.4.1-cuda-compile, which `scripts/setup.sh --cuda-compile` builds once from
# Debian's trilinos source and caches (Kokkos 3.4.1 with CUDA for sm_75 and Serial, adapted to CUDA 12-13
# for compiling only). The build goes to build/cuda-compile with the `cuda` preset's settings. Kokkos 4.x
# differs from 3.4.1 in places, so this does not replace a build against Kokkos 4.x (perf/gpu-check.sh),
# but nvcc's rules for device code (extended lambdas, host-only calls in kernels) are the same.
# --resources then compiles src/ensemble.cpp (which holds the engine's kernels) once more with nvcc's
# --resource-usage and prints, per kernel, the most registers, stack bytes and spill bytes of its
# instantiations for sm_75 (about a minute).
# Exit status: 0 if everything compiled and linked, 1 if not, 2 if the machine has no nvcc.
set -euo pipefail

say() { printf '[cuda-compile] %s\n' "$*" >&2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

jobs="${SPHSHEAR_JOBS:-$(nproc 2>/dev/null || echo 2)}"
resources=0
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,16p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --resources) resources=1 ;;
    --jobs) [ $# -ge 2 ] || { say "error: --jobs needs a value"; exit 2; }; jobs="$2"; shift ;;
    --jobs=*) jobs="${1#--jobs=}" ;;
    *) say "error: unknown argument '$1' (allowed: --jobs N, --resources)"; exit 2 ;;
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
[ "$resources" = 1 ] || exit 0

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
