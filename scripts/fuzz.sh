#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/CMakeLists.txt: clang, AddressSanitizer, UndefinedBehaviorSanitizer) and
# runs each for a bounded time from its seed corpus in tests/fuzz-corpus/ (docs/fuzzing.md).
#
#   bash scripts/fuzz.sh [SECONDS] [--keep DIR] [--gate config|all]
#
# SECONDS: per target (default 60). The targets: fuzz_config (the TOML loaders of run inputs, --set overrides,
# sweeps and laws files) and fuzz_hdf5 (the readers of run, sweep, analysis and laws files). Exit status 1
# when a target found a crash, a leak, a timeout (10 s per input) or an out-of-memory (2 GiB); the input that
# did it is kept in DIR (default: a new directory under /tmp, printed), to replay with `build/fuzz/fuzz_X FILE`.
# --gate config: only fuzz_config decides the exit status; fuzz_hdf5 runs and reports (CI: libhdf5 1.10.8
# itself crashes, hangs and leaks on damaged files, and not every finding is told apart from sphshear's own
# yet; docs/fuzzing.md).
set -euo pipefail
say() { printf '[fuzz] %s\n' "$*" >&2; }
die() { printf '[fuzz] error: %s\n' "$*" >&2; exit 2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
seconds=60
keep=""
gate=all
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,10p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --keep) [ $# -ge 2 ] || die "--keep needs a directory"; keep="$2"; shift ;;
    --gate) [ $# -ge 2 ] || die "--gate needs config or all"; gate="$2"; shift
            case "$gate" in config|all) ;; *) die "--gate must be config or all" ;; esac ;;
    *[!0-9]*|"") die "SECONDS must be a whole number, got '$1'" ;;
    *) seconds="$1" ;;
  esac
  shift
done

# clang with its libFuzzer runtime, and the loaders' libraries (Debian packages).
missing=()
command -v clang++ >/dev/null || missing+=(clang)
ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1 || missing+=(libclang-rt-14-dev)
for p in libhdf5-dev libfmt-dev libtomlplusplus-dev cmake ninja-build; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  [ "$(id -u)" = 0 ] || die "missing packages (${missing[*]}): install them as root"
  say "installing ${missing[*]}"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
fi

build="$root/build/fuzz"
say "building the fuzz targets in $build"
cmake -S "$root/fuzz" -B "$build" -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE= >/dev/null
cmake --build "$build" -- -j"${SPHSHEAR_JOBS:-$(nproc)}" >/dev/null

work=$(mktemp -d "${TMPDIR:-/tmp}/sphshear-fuzz.XXXXXX")
out="${keep:-$work/found}"
mkdir -p "$out"
status=0
for t in config hdf5; do
  corpus="$work/corpus-$t"
  mkdir -p "$corpus"
  cp "$root/tests/fuzz-corpus/$t/"* "$corpus/"
  [ "$t" = config ] && cp "$root/inputs/"*.toml "$corpus/"
  max_len=$([ "$t" = config ] && echo 8192 || echo 262144)
  say "fuzz_$t: ${seconds} s from $(ls "$corpus" | wc -l) seed inputs"
  log="$work/fuzz_$t.log"
  rc=0
  # A damaged HDF5 file can make libhdf5 ask malloc for terabytes (a size field it trusts); glibc returns
  # NULL for that and libhdf5 reports an error, so the sanitizer does the same instead of stopping, and a
  # single allocation is not the fuzzer's out-of-memory (the 2 GiB RSS limit still is).
  # fuzz/lsan.supp: a leak of libhdf5 itself when it fails to open a damaged file.
  # (fast_unwind_on_malloc=0: libhdf5 has no frame pointers, and the suppression needs the whole stack.)
  export ASAN_OPTIONS="allocator_may_return_null=1:fast_unwind_on_malloc=0:handle_abort=1"
  export LSAN_OPTIONS="suppressions=$root/fuzz/lsan.supp"
  # fuzz_hdf5 runs its inputs in child processes (-fork=1) and goes on after one that crashes or hangs:
  # libhdf5 1.10.8 can crash or loop without end on a damaged file (docs/fuzzing.md). Every such input is
  # replayed below and fails the run unless the replay stops inside libhdf5.
  fork=()
  [ "$t" = hdf5 ] && fork=(-fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=0)
  (cd "$work" && "$build/fuzz_$t" "$corpus" "${fork[@]}" -max_total_time="$seconds" -max_len="$max_len" \
    -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=4194304 -artifact_prefix="$out/fuzz_$t-" \
    -print_final_stats=1) >"$log" 2>&1 || rc=$?
  # In fork mode the exit status is that of the last child; the run is complete when it says so, and the
  # inputs it kept are judged below.
  [ "$t" = hdf5 ] && grep -q 'INFO: fuzzed for' "$log" && rc=0
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1 || true)
  [ -n "$runs" ] || runs=$(grep -oE '#[0-9]+' "$log" | tail -1 | tr -d '#' || true)
  known=0
  for f in "$out/fuzz_$t-"crash-* "$out/fuzz_$t-"timeout-* "$out/fuzz_$t-"leak-* "$out/fuzz_$t-"oom-*; do
    [ -e "$f" ] || continue
    # Replay for 20 s, then SIGABRT: the sanitizer prints where the process was. The first frame outside
    # the sanitizer, libc (libc.so, or its sources under sysdeps/) and the fuzzer says whose code it was in.
    top=$(timeout -s ABRT 20 "$build/fuzz_$t" "$f" 2>&1 | grep -E '^ +#[0-9]+ ' \
          | grep -v -E '__asan|__sanitizer|__lsan|__interceptor_|libc\.so|sysdeps/|fuzzer::|in (raise|abort)' | head -1 || true)
    case "$f" in *leak-*|*oom-*) top="" ;; esac
    if printf '%s' "$top" | grep -q 'libhdf5'; then
      known=$((known + 1))
    else
      rc=1
      say "fuzz_$t: $(basename "$f") stops outside libhdf5: ${top:-(no stack: a leak, an out-of-memory or not reproduced)}"
    fi
  done
  if [ "$rc" -ne 0 ]; then
    if [ "$gate" = all ] || [ "$t" = config ]; then status=1; else say "fuzz_$t: reported, not gating (--gate $gate)"; fi
    say "fuzz_$t FAILED after ${runs:-?} executions (exit $rc): $(grep -m1 -E 'ERROR|runtime error|SUMMARY' "$log" || true)"
    say "the input is in $out; the log: $log"
  else
    say "fuzz_$t: ${runs:-?} executions, no crash, leak, hang or out-of-memory in sphshear's code$([ "$known" -gt 0 ] && echo "; $known inputs crash or hang inside libhdf5 (kept in $out)")"
    [ "$known" -gt 0 ] && keep="${keep:-$out}"
  fi
done
[ "$status" = 0 ] && [ -z "$keep" ] && rm -rf "$work"
exit "$status"
