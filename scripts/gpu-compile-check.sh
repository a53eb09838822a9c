#!/usr/bin/env bash
# Compile check for GPUs on a machine without one: builds every target of the project (library, sphshear,
# tests, benchmarks) for CUDA and for HIP, so that device code which a GPU compiler rejects is found here.
# It runs nothing.
#
#   bash scripts/gpu-compile-check.sh [--backend cuda|hip|all] [--jobs N] [--resources]
#                                     [--kokkos-source DIR [--kokkos-kernels-source DIR]]
#
# Each backend compiles against a Kokkos 3.4.1 that `scripts/setup.sh --gpu-compile BACKEND` builds once
# from Debian's trilinos source and caches: with CUDA for sm_75 (adapted to CUDA 12-13) and the machine's
# nvcc, or with HIP for gfx908 and Debian's hipcc (ROCm 5.2, which setup.sh installs as root). The builds go
# to build/cuda-compile and build/hip-compile with the `cuda` and `hip` presets' settings. Kokkos 4.x
# differs from 3.4.1 in places, so this does not replace a build against Kokkos 4.x (perf/gpu-check.sh),
# but the compilers' rules for device code (extended lambdas, host-only calls in kernels) are the same.
# With --kokkos-source DIR the check compiles against the Kokkos 4.x of that source tree instead
# (`scripts/setup.sh --kokkos-source DIR --backend BACKEND`): CUDA for sm_90 (HOPPER90) with the machine's
# nvcc, HIP for gfx90a (AMD_GFX90A) with hipcc, into build/cuda-compile-kokkos4 and build/hip-compile-kokkos4.
#   --backend    which to check (default all: HIP, and CUDA where nvcc is installed)
#   --resources  then compiles src/engine/ensemble.cpp (the engine's kernels) once more per backend with the
#                compiler's resource report and prints, per kernel, the most registers, stack (scratch)
#                bytes and spills of its instantiations, and for HIP the least occupancy (about a minute)
# Exit status: 0 if everything compiled and linked, 1 if not, 2 for bad arguments or a missing compiler.
set -euo pipefail

say() { printf '[gpu-compile] %s\n' "$*" >&2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

jobs="${SPHSHEAR_JOBS:-$(nproc 2>/dev/null || echo 2)}"
backend=all
resources=0
ksrc=""
kksrc=""
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,23p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --backend) [ $# -ge 2 ] || { say "error: --backend needs a value (cuda, hip or all)"; exit 2; }; backend="$2"; shift ;;
    --backend=*) backend="${1#--backend=}" ;;
    --resources) resources=1 ;;
    --jobs) [ $# -ge 2 ] || { say "error: --jobs needs a value"; exit 2; }; jobs="$2"; shift ;;
    --jobs=*) jobs="${1#--jobs=}" ;;
    --kokkos-source) [ $# -ge 2 ] || { say "error: --kokkos-source needs a directory"; exit 2; }; ksrc="$2"; shift ;;
    --kokkos-kernels-source) [ $# -ge 2 ] || { say "error: --kokkos-kernels-source needs a directory"; exit 2; }; kksrc="$2"; shift ;;
    *) say "error: unknown argument '$1' (allowed: --backend cuda|hip|all, --jobs N, --resources, --kokkos-source DIR, --kokkos-kernels-source DIR)"; exit 2 ;;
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

# compile BACKEND: configure its preset against the compile-check Kokkos and build every target.
compile() {
  local b=$1 start out kroot bdir status errors warnings elapsed
  start=$(date +%s)
  if [ -n "$ksrc" ]; then
    local arch=HOPPER90 extra=()
    [ "$b" = hip ] && arch=AMD_GFX90A
    [ -n "$kksrc" ] && extra=(--kokkos-kernels-source "$kksrc")
    out=$(bash scripts/setup.sh --kokkos-source "$ksrc" "${extra[@]}" --backend "$b" --arch "$arch" --jobs "$jobs") \
      || { say "FAILED: scripts/setup.sh --kokkos-source $ksrc --backend $b"; return 1; }
    bdir="build/$b-compile-kokkos4"
  else
    out=$(bash scripts/setup.sh --gpu-compile "$b" --jobs "$jobs") || { say "FAILED: scripts/setup.sh --gpu-compile $b"; return 1; }
    bdir="build/$b-compile"
  fi
  kroot="${out##*$'\n'}"
  [ -f "$kroot/lib/cmake/Kokkos/KokkosConfig.cmake" ] || { say "error: scripts/setup.sh reported '$kroot', which holds no Kokkos"; return 1; }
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
  # (hipcc prints a Python traceback of rocm_agent_enumerator when the machine has no AMD GPU; its
  # 'FileNotFoundError:' matches neither count.)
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

# resources BACKEND: src/engine/ensemble.cpp (the engine's kernels) compiled once more with the compiler's resource
# report (nvcc --resource-usage; clang's kernel-resource-usage remarks for HIP), the object to a scratch
# file, and a table of the largest figures over each kernel's instantiations.
resources() {
  local b=$1 bdir="build/$1-compile${ksrc:+-kokkos4}" obj=CMakeFiles/sphshear_core.dir/src/engine/ensemble.cpp.o cmd
  cmd=$(cd "$bdir" && ninja -t commands "$obj" | tail -n 1)
  cmd=$(printf '%s' "$cmd" | sed -e 's# -MD -MT [^ ]* -MF [^ ]*##' -e "s# -o $obj# -o resources.o#")
  case "$b" in
    cuda) case "$cmd" in *nvcc_wrapper*) ;; *) say "error: no nvcc_wrapper command for $obj in $bdir"; return 1 ;; esac
          cmd=$(printf '%s' "$cmd" | sed -e 's# -arch=# --resource-usage -arch=#') ;;
    hip)  case "$cmd" in *hipcc*) ;; *) say "error: no hipcc command for $obj in $bdir"; return 1 ;; esac
          cmd=$(printf '%s' "$cmd" | sed -e 's#hipcc #hipcc -Rpass-analysis=kernel-resource-usage #') ;;
  esac
  say "$b: compiling src/engine/ensemble.cpp with the resource report (log: $bdir/resources.log)"
  (cd "$bdir" && eval "$cmd") >"$bdir/resources.log" 2>&1 || { tail -n 20 "$bdir/resources.log" >&2; say "FAILED: $b: the resource build"; return 1; }
  rm -f "$bdir/resources.o"
  local target="CUDA sm_75"
  [ "$b" = hip ] && target="HIP gfx908"
  if [ -n "$ksrc" ]; then target="CUDA sm_90"; [ "$b" = hip ] && target="HIP gfx90a"; fi
  python3 - "$b" "$bdir/resources.log" "$target" <<'PYEOF'
import collections, re, subprocess, sys
backend, log, target = sys.argv[1], sys.argv[2], sys.argv[3]
def num(pat, text):
    m = re.search(pat, text)
    return int(m.group(1)) if m else 0
entries = []  # (mangled name, registers, stack or scratch bytes, spills, occupancy or None, SGPR spills)
current, frame = None, ""
for line in open(log):
    if backend == "cuda":
        m = re.search(r"Compiling entry function '([^']+)'", line)
        if m:
            current = m.group(1)
        elif current and "stack frame" in line:
            frame = line
        elif current and "Used" in line and "registers" in line:
            entries.append([current, num(r"Used (\d+) registers", line), num(r"(\d+) bytes stack frame", frame),
                            num(r"(\d+) bytes spill stores", frame) + num(r"(\d+) bytes spill loads", frame), None, 0])
            current, frame = None, ""
    else:
        m = re.search(r"remark: Function Name: (\S+)", line)
        if m:
            entries.append([m.group(1), 0, 0, 0, None, 0])
        elif entries and "remark:" in line:
            e = entries[-1]
            if re.search(r"remark:\s+VGPRs: ", line): e[1] = num(r"VGPRs: (\d+)", line)
            elif "ScratchSize" in line: e[2] = num(r"\]: (\d+)", line)
            # VGPR spills go to scratch memory; SGPR spills to lanes of VGPRs (no memory traffic).
            elif "VGPRs Spill:" in line: e[3] = num(r"Spill: (\d+)", line)
            elif "SGPRs Spill:" in line: e[5] = num(r"Spill: (\d+)", line)
            elif "Occupancy" in line: e[4] = num(r"\]: (\d+)", line)
names = subprocess.run(["c++filt"], input="\n".join(e[0] for e in entries), capture_output=True, text=True).stdout.split("\n")
kernels = collections.defaultdict(list)
for e, name in zip(entries, names):
    m = re.search(r"sph::(?:detail::)?(\w+)[<(]", name)
    kernels[m.group(1) if m else "(Kokkos internal)"].append(e[1:])
if backend == "cuda":
    print(f"{'kernel (' + target + ', src/engine/ensemble.cpp)':40s} {'instances':>9s} {'registers':>9s} {'stack B':>8s} {'spill B':>8s}")
else:
    print(f"{'kernel (' + target + ', src/engine/ensemble.cpp)':40s} {'instances':>9s} {'VGPRs':>9s} {'scratch B':>9s} {'VGPRs spilled':>13s} {'SGPRs spilled':>13s} {'waves/SIMD':>10s}")
for name, v in sorted(kernels.items(), key=lambda kv: -max(x[0] for x in kv[1])):
    if backend == "cuda":
        row = f"{name:40s} {len(v):9d} {max(x[0] for x in v):9d} {max(x[1] for x in v):8d} {max(x[2] for x in v):8d}"
    else:  # occupancy 0: a device function that is not a kernel of its own
        row = (f"{name:40s} {len(v):9d} {max(x[0] for x in v):9d} {max(x[1] for x in v):9d} {max(x[2] for x in v):13d}"
               f" {max(x[4] for x in v):13d}")
        occupancy = [x[3] for x in v if x[3]]
        row += f" {min(occupancy):10d}" if occupancy else f" {'-':>10s}"
    print(row)
PYEOF
}
for b in $backends; do resources "$b" || exit 1; done
