#!/usr/bin/env bash
# Runs the benchmarks of perf/ (bench_kernels and bench_step) on 1 and 2 threads and prints one table.
#
#   bash perf/run.sh [BUILD_DIR] [--quick]
#
# BUILD_DIR (default build/openmp; relative to the repository root, or absolute) is a configured and built
# tree with the benchmarks (SPHSHEAR_ENABLE_BENCHMARKS=ON, the default). Everything goes to
# BUILD_DIR/perf-results/: bench_kernels.threadsN.json (Google Benchmark JSON), bench_step.threadsN.json,
# the console output of each run (*.txt), and summary.txt / summary.json (the table printed at the end).
# --quick runs every benchmark briefly (no 1e6 case): a check that the script works, not a measurement.
# Environment: SPHSHEAR_BENCH_THREADS (thread counts, default "1 2"), SPHSHEAR_BENCH_MIN_TIME (seconds per
# Google Benchmark benchmark, default 0.5), OMP_PROC_BIND / OMP_PLACES (default spread / threads).
# On a GPU build (the default execution space is not the host) each benchmark runs once, on the device.
# Takes about 3 minutes on 2 cores. Measure on a quiet machine: the load average is printed and recorded.
set -euo pipefail

say() { printf '[perf] %s\n' "$*" >&2; }
die() { printf '[perf] error: %s\n' "$*" >&2; exit 1; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

build=""
quick=0
for arg in "$@"; do
  case "$arg" in
    -h|--help) sed -n '2,14p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --quick) quick=1 ;;
    -*) die "unknown option '$arg' (usage: bash perf/run.sh [BUILD_DIR] [--quick])" ;;
    *) [ -z "$build" ] || die "more than one BUILD_DIR given ('$build', '$arg')"; build="$arg" ;;
  esac
done
build="${build:-build/openmp}"
case "$build" in /*) ;; *) build="$root/$build" ;; esac
[ -d "$build" ] || die "build directory $build does not exist (build first: bash scripts/build.sh)"
bk="$build/perf/bench_kernels"
bs="$build/perf/bench_step"
for b in "$bk" "$bs"; do
  [ -x "$b" ] || die "$b not found: build the benchmarks (cmake --build $build; they need SPHSHEAR_ENABLE_BENCHMARKS=ON and Google Benchmark)"
done

out="$build/perf-results"
mkdir -p "$out"
export OMP_PROC_BIND="${OMP_PROC_BIND:-spread}"
export OMP_PLACES="${OMP_PLACES:-threads}"

space=$("$bs" --print-space)
threads="${SPHSHEAR_BENCH_THREADS:-1 2}"
device=0
case "$space" in
  *" device") device=1; threads="1"; say "execution space $space: one run per benchmark (thread counts do not apply)" ;;
esac
min_time="${SPHSHEAR_BENCH_MIN_TIME:-0.5}"
kernel_args=(--benchmark_counters_tabular=true)
step_args=()
if [ "$quick" = 1 ]; then
  kernel_args+=(--benchmark_min_time=0.01 '--benchmark_filter=/(1000|125000)/')
  step_args+=(--quick)
else
  kernel_args+=("--benchmark_min_time=$min_time")
fi
# On a GPU one small member cannot fill the device: time ensembles up to the size of the full tier and beyond.
[ "$device" = 1 ] && [ "$quick" = 0 ] && step_args+=(--ensemble 1,16,64,256)
# On the host both pair lists (run.pair_list): half, the default there, first (the targets use the first).
[ "$device" = 0 ] && [ "$quick" = 0 ] && step_args+=(--pair-list half,full)

load_start=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo unknown)
say "$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | sed 's/.*: //'), load average $load_start"
say "OMP_PROC_BIND=$OMP_PROC_BIND OMP_PLACES=$OMP_PLACES, thread counts: $threads, results in $out"
case "$load_start" in
  unknown) ;;
  *) awk -v l="${load_start%% *}" 'BEGIN { exit !(l >= 1.0) }' \
       && say "warning: load average ${load_start%% *} >= 1: other work is running, the figures will be low" ;;
esac

rm -f "$out"/bench_kernels.threads*.json "$out"/bench_step.threads*.json
start=$(date +%s)
for t in $threads; do
  # Kokkos 3.4 knows only --kokkos-threads; on a device no host thread count is passed at all.
  thread_arg=("--kokkos-threads=$t")
  [ "$device" = 0 ] || thread_arg=()
  say "bench_kernels, $t thread(s)"
  "$bk" "${thread_arg[@]}" "${kernel_args[@]}" \
    "--benchmark_out=$out/bench_kernels.threads$t.json" --benchmark_out_format=json \
    2>&1 | tee "$out/bench_kernels.threads$t.txt"
  say "bench_step, $t thread(s)"
  "$bs" "${thread_arg[@]}" "${step_args[@]}" --json "$out/bench_step.threads$t.json" \
    2>&1 | tee "$out/bench_step.threads$t.txt"
done
load_end=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo unknown)
say "benchmarks took $(( $(date +%s) - start )) s; load average at the end $load_end"

if ! command -v python3 >/dev/null; then
  say "python3 not found: no summary table (the JSON files and the tables above are complete)"
  exit 0
fi
python3 - "$out" "$load_start" "$load_end" "$threads" "$quick" <<'PY' | tee "$out/summary.txt"
import json, os, sys

out, load_start, load_end, threads, quick = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4].split(), sys.argv[5] == "1"
step, kern = {}, {}
for t in threads:
    with open(os.path.join(out, f"bench_step.threads{t}.json")) as f:
        step[t] = json.load(f)
    with open(os.path.join(out, f"bench_kernels.threads{t}.json")) as f:
        kern[t] = json.load(f)

ctx = step[threads[0]]["context"]
print()
print(f"sphshear benchmarks: {ctx['execution_space']}, Kokkos {ctx['kokkos_version']}, {ctx['cpu_model']}, "
      f"nproc {ctx['nproc']}, {ctx['cpu_mhz']:.0f} MHz, {ctx['isa']} (compiled for {ctx['compiled_isa']})")
print(f"load average: {load_start} at the start, {load_end} at the end")
if ctx.get("peak_gflops_threads") is None:
    print("peak DP: not given (the execution space is a device; the host CPU's peak does not apply)")
else:
    print(f"peak DP (host CPU): {ctx['peak_gflops_machine']:.1f} GFLOP/s = {ctx['physical_cores']} cores x "
          f"{ctx['cpu_mhz'] / 1e3:.3f} GHz x {ctx['dp_flop_per_cycle_per_core']} FLOP/cycle ({ctx['isa']}, from /proc/cpuinfo)"
          + (f"; clock measured by bench_step: {ctx['measured_mhz']:.0f} MHz" if ctx.get("measured_mhz") else ""))
print()

def fmt(x, spec):
    return "-" if x is None else format(x, spec)

# ---- Step ----
print("Simulation::step()  (skin: run.neighbor_skin in h, 0 = neighbour list rebuilt every step; rebuild/100: "
      "rebuilds per 100 steps)")
hdr = (f"{'case':<17} {'N':>7} {'thr':>3} {'us/step':>10} {'steps/s':>9} {'particle-steps/s':>16} {'rebuild/100':>11} "
       f"{'GFLOP/s':>8} {'%peak':>6} {'others%':>7}")
print(hdr)
cases = [c["label"] for c in step[threads[0]]["cases"]]
worst_others = 0.0
by = {(t, c["label"]): c for t in threads for c in step[t]["cases"]}
for name in cases:
    for t in threads:
        c = by.get((t, name))
        if c is None:
            continue
        frac = c.get("fraction_of_peak")
        print(f"{name:<17} {c['n_particles']:>7} {step[t]['context']['threads']:>3} {c['us_per_step']:>10.1f} "
              f"{c['steps_per_second']:>9.1f} {c['particle_steps_per_second']:>16.4g} {c['rebuilds_per_100_steps']:>11.1f} "
              f"{c['gflops']:>8.2f} {fmt(None if frac is None else 100 * frac, '6.2f'):>6} "
              f"{fmt(100 * c['others_cpu'] if c.get('others_cpu') is not None else None, '7.1f'):>7}")
        worst_others = max(worst_others, c.get("others_cpu") or 0.0)
print()
print("share of each phase of step() (StepTimer: the same step() with its phases fenced; us/step, % of the phase sum)")
groups = list(step[threads[0]]["cases"][0]["kernels_us_per_step"].keys())
print(f"{'case':<17} {'thr':>3} " + " ".join(f"{g:>18}" for g in groups) + f" {'fenced':>9} {'step()':>9}")
for name in cases:
    for t in threads:
        c = by.get((t, name))
        if c is None:
            continue
        k = c["kernels_us_per_step"]
        tot = sum(k.values()) or 1.0
        print(f"{name:<17} {step[t]['context']['threads']:>3} "
              + " ".join(f"{k[g]:>9.1f} ({100 * k[g] / tot:4.1f}%)" for g in groups)
              + f" {c['timed_us_per_step']:>9.1f} {c['us_per_step']:>9.1f}")
print()
ens = {t: step[t].get("ensemble", []) for t in threads}
if any(ens.values()):
    first = next(e for t in threads for e in ens[t])
    print(f"Ensemble::step(): K members of N = {first['n_particles_per_member']} (skin {first['skin']:g}); "
          "throughput in particle-steps/s, and relative to K = 1")
    print(f"{'K':>4} {'thr':>3} {'us/ens.step':>12} {'member-steps/s':>15} {'particle-steps/s':>16} {'vs K=1':>7} "
          f"{'rebuild/100':>11} {'others%':>7}")
    for t in threads:
        base = next((e["particle_steps_per_second"] for e in ens[t] if e["members"] == 1), None)
        for e in ens[t]:
            rel = "-" if not base else f"{e['particle_steps_per_second'] / base:.2f}x"
            print(f"{e['members']:>4} {step[t]['context']['threads']:>3} {e['us_per_step']:>12.1f} "
                  f"{e['member_steps_per_second']:>15.4g} {e['particle_steps_per_second']:>16.4g} {rel:>7} "
                  f"{e['rebuilds_per_100_member_steps']:>11.1f} {fmt(100 * e['others_cpu'] if e.get('others_cpu') is not None else None, '7.1f'):>7}")
            worst_others = max(worst_others, e.get("others_cpu") or 0.0)
    print()

# ---- Kernels ----
print("kernels (bench_kernels): us per call, M particles/s, M pairs/s, GFLOP/s")
rows = {}
order = []
for t in threads:
    for b in kern[t]["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration":
            continue
        key = b["name"].replace("/manual_time", "")
        if key not in rows:
            rows[key] = {}
            order.append(key)
        rows[key][t] = b
unit_scale = {"ns": 1e-3, "us": 1.0, "ms": 1e3, "s": 1e6}
print(f"{'kernel/N':<26} " + " ".join(f"{'[' + t + ' thr] us':>13} {'Mpart/s':>8} {'Mpair/s':>8} {'GFLOP/s':>7}" for t in threads)
      + ("  speedup" if len(threads) > 1 else ""))
for key in order:
    line = f"{key:<26} "
    us = {}
    for t in threads:
        b = rows[key].get(t)
        if b is None:
            line += f"{'-':>13} {'-':>8} {'-':>8} {'-':>7} "
            continue
        us[t] = b["real_time"] * unit_scale.get(b.get("time_unit", "us"), 1.0)
        mp = b.get("items_per_second")
        pp = b.get("pairs_per_second")
        fl = b.get("flop_per_second")
        bw = b.get("bytes_per_second")
        line += (f"{us[t]:>13.1f} {fmt(None if mp is None else mp / 1e6, '8.2f'):>8} "
                 f"{fmt(None if pp is None else pp / 1e6, '8.1f'):>8} {fmt(None if fl is None else fl / 1e9, '7.2f'):>7} ")
        if bw is not None:
            line += f"[{bw / 1e9:.1f} GB/s] "
        ops = b.get("ops_per_second")
        if ops is not None:
            mhz = step[t]["context"].get("measured_mhz") or ctx.get("measured_mhz")
            line += f"[{ops / 1e9:.3f} Gop/s" + (f", {mhz * 1e6 / ops:.1f} cycles/op at {mhz:.0f} MHz" if mhz else "") + "] "
        worst_others = max(worst_others, b.get("others_cpu") or 0.0)
    if len(threads) > 1 and threads[0] in us and threads[-1] in us:
        line += f" {us[threads[0]] / us[threads[-1]]:6.2f}x"
    print(line.rstrip())
print()

print(f"other processes used at most {100 * worst_others:.1f}% of the machine during any one benchmark"
      + (" (--quick: too short to tell)" if quick else
         " -- WARNING: other work competed with the benchmarks, re-run on a quiet machine" if worst_others > 0.05 else ""))
# The speed of each CPU alone (bench_step's probe: the default step on the Serial backend, pinned), at the
# start and the end of each bench_step run. A VM's CPUs can differ without any process of this machine
# showing it: threaded figures are then bound by the slowest.
worst_ratio = 1.0
for t in threads:
    for when in ("start", "end"):
        speeds = step[t]["context"].get(f"cpu_us_per_step_at_{when}") or {}
        if speeds:
            worst_ratio = min(worst_ratio, min(speeds.values()) / max(speeds.values()))
            print(f"CPU speeds, bench_step {t} thread(s), at the {when}: "
                  + ", ".join(f"{cpu} {us:.1f} us/step" for cpu, us in speeds.items()))
if worst_ratio < 0.9:
    print(f"WARNING: the CPUs differed in speed (fastest / slowest down to {worst_ratio:.2f}): threaded figures are "
          "bound by the slowest CPU; re-run when they agree")
print()

# ---- Targets (docs/performance.md) ----
summary = {"load_average_start": load_start, "load_average_end": load_end, "max_others_cpu": worst_others,
           "cpu_speed_ratio_min": worst_ratio, "targets": []}
if "2" in threads and ctx["execution_space"] != "Cuda" and ctx["execution_space"] != "HIP":
    print("targets (2 threads)")
    def target(name, what, measured, goal, larger_is_better=True):
        ok = measured >= goal if larger_is_better else measured <= goal
        factor = goal / measured if larger_is_better else measured / goal
        print(f"  {what:<62} measured {measured:>10.4g}  target {goal:>8.4g}  "
              + ("met" if ok else f"missing: {factor:.1f}x to go"))
        summary["targets"].append({"case": name, "what": what, "measured": measured, "target": goal, "met": ok,
                                   "factor_to_go": 1.0 if ok else factor})
    # The targets are for step() as a run uses it: the default input's run.neighbor_skin (else the first skin)
    # and the first pair list (half on the host, run.pair_list = "auto").
    def case_for(t, name):
        mine = [c for c in step[t]["cases"] if c["name"] == name]
        default_skin = step[t]["context"].get("default_skin")
        pick = [c for c in mine if c["skin"] == default_skin] or mine
        return pick[0] if pick else None
    c = case_for("2", "default")
    if c is not None:
        target(c["label"], f"N=1000 ({c['label']}): particle-steps/s on 2 threads", c["particle_steps_per_second"], 1e7)
        target(c["label"], f"N=1000 ({c['label']}): us/step on 2 threads", c["us_per_step"], 100.0, larger_is_better=False)
    c = case_for("2", "cell50")
    if c is not None:
        target(c["label"], f"N=125000 ({c['label']}): particle-steps/s on 2 threads", c["particle_steps_per_second"], 1e7)
        c1 = case_for("1", "cell50") if "1" in threads else None
        if c1 is not None:
            target(c["label"], f"N=125000 ({c['label']}): speedup 1 -> 2 threads", c1["us_per_step"] / c["us_per_step"], 1.8)
summary["step"] = {t: step[t] for t in threads}
with open(os.path.join(out, "summary.json"), "w") as f:
    json.dump(summary, f, indent=1)
PY
say "summary: $out/summary.txt, $out/summary.json"
