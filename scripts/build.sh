#!/usr/bin/env bash
# Install what is missing, then configure and build sphshear with one of the CMake presets.
#
#   scripts/build.sh [PRESET] [EXTRA CMAKE CONFIGURE ARGS...]
#
# PRESET is one of openmp (default), serial, asan, cuda, hip (see CMakePresets.json); the build goes to
# build/PRESET. openmp, serial and asan run scripts/setup.sh, which installs missing Debian packages (as
# root) and builds Kokkos 3.4.1 + Kokkos Kernels (OpenMP + Serial) into its cached prefix if needed
# ($SPHSHEAR_DEPS, else /opt/sphshear-deps as root, else ~/.cache/sphshear-deps); that prefix is passed as
# Kokkos_ROOT; with Kokkos_ROOT in the environment they build against that Kokkos instead (e.g. a Kokkos 4.x
# of `scripts/setup.sh --kokkos-source DIR`). cuda and hip need Kokkos_ROOT in the environment (your Kokkos
# 4.x with CUDA or HIP) and only install the Debian packages. SPHSHEAR_BUILD_DIR=DIR builds into DIR instead
# of build/PRESET (its tests: ctest --test-dir DIR -LE '^(long|benchmark)$'). Uses all cores (override with
# SPHSHEAR_JOBS=N).
set -euo pipefail

say() { printf '[build] %s\n' "$*" >&2; }
die() { printf '[build] error: %s\n' "$*" >&2; exit 1; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"

preset="${1:-openmp}"
if [ $# -gt 0 ]; then shift; fi
case "$preset" in
  -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  openmp|serial|asan|cuda|hip) ;;
  *) die "unknown preset '$preset' (allowed: openmp, serial, asan, cuda, hip)" ;;
esac
jobs="${SPHSHEAR_JOBS:-$(nproc 2>/dev/null || echo 2)}"

kokkos_args=()
case "$preset" in
  cuda|hip)
    gpu=$([ "$preset" = cuda ] && echo CUDA || echo HIP)
    [ -n "${Kokkos_ROOT:-}" ] || die "preset '$preset' needs Kokkos_ROOT set to your Kokkos 4.x install with $gpu \
(and Kokkos Kernels), e.g. Kokkos_ROOT=\$HOME/kokkos-4-$preset bash scripts/build.sh $preset"
    [ -d "$Kokkos_ROOT" ] || die "Kokkos_ROOT=$Kokkos_ROOT is not a directory"
    if [ "$preset" = cuda ] && [ ! -x "$Kokkos_ROOT/bin/nvcc_wrapper" ]; then
      die "$Kokkos_ROOT/bin/nvcc_wrapper not found: is Kokkos_ROOT a Kokkos install built with CUDA?"
    fi
    if [ "$preset" = hip ] && ! command -v hipcc >/dev/null; then
      die "hipcc is not on PATH (add ROCm's bin directory, e.g. /opt/rocm/bin)"
    fi
    bash scripts/setup.sh --no-kokkos --jobs "$jobs"
    say "Kokkos from Kokkos_ROOT=$Kokkos_ROOT"
    ;;
  *)
    if [ -n "${Kokkos_ROOT:-}" ]; then
      [ -f "$Kokkos_ROOT/lib/cmake/Kokkos/KokkosConfig.cmake" ] || [ -f "$Kokkos_ROOT/lib64/cmake/Kokkos/KokkosConfig.cmake" ] \
        || die "Kokkos_ROOT=$Kokkos_ROOT holds no Kokkos install (no lib/cmake/Kokkos/KokkosConfig.cmake)"
      bash scripts/setup.sh --no-kokkos --jobs "$jobs"
      say "Kokkos from Kokkos_ROOT=$Kokkos_ROOT"
      kokkos_args=("-DKokkos_ROOT=$Kokkos_ROOT")
    else
      out=$(bash scripts/setup.sh --jobs "$jobs")
      kroot="${out##*$'\n'}"
      [ -f "$kroot/lib/cmake/Kokkos/KokkosConfig.cmake" ] || [ -f "$kroot/lib64/cmake/Kokkos/KokkosConfig.cmake" ] \
        || die "scripts/setup.sh did not report a Kokkos install (last line: '$kroot')"
      kokkos_args=("-DKokkos_ROOT=$kroot")
    fi
    ;;
esac

bdir="${SPHSHEAR_BUILD_DIR:-build/$preset}"
mkdir -p "$bdir"
say "configuring preset $preset in $bdir"
if ! cmake --preset "$preset" -B "$bdir" "${kokkos_args[@]}" "$@" >"$bdir/configure.log" 2>&1; then
  cat "$bdir/configure.log" >&2
  die "cmake --preset $preset failed (log: $bdir/configure.log)"
fi
grep -E '^-- sphshear:' "$bdir/configure.log" | sed 's/^-- /[build] /' >&2 || true
grep -iE 'CMake Warning' -A 6 "$bdir/configure.log" >&2 || true
say "building with $jobs jobs"
cmake --build "$bdir" -j "$jobs"
say "done: $bdir/sphshear"
