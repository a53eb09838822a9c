#!/usr/bin/python3
"""Paired comparison of two bench_step builds (or two environments of one build) on a noisy machine.

    /usr/bin/python3 perf/compare.py [options] A B

A and B are bench_step binaries, each optionally prefixed by environment settings and '@', e.g.
    build/openmp/perf/bench_step
    SPHSHEAR_ROW_BLOCKS=1@build/openmp/perf/bench_step
    OMP_WAIT_POLICY=active,SPHSHEAR_PAIR_GEOMETRY=recompute@/tmp/old/bench_step

Each round runs A and then B (B first in every other round), with the same arguments, and takes the ratio
of the two figures of every case: the speed-up of B over A, i.e. time(A) / time(B) for the single-run cases
(us per step) and rate(B) / rate(A) for the ensemble cases (member-steps/s). A virtual machine whose host
changes speed by tens of per cent within minutes spoils a comparison of two separate sets of runs; the ratio
within a round, taken seconds apart, keeps much less of that. The figures: the median of the per-round
speed-ups with the quartiles, once over all rounds and once over the rounds in which both runs found their
CPUs equally fast (bench_step's per-CPU probes, at the start and the end, within --equal; threaded figures
are bound by the slower CPU).

Options:
  --rounds R         rounds (default 10)
  --threads T        --kokkos-threads of both (default 2)
  --n-per-side LIST  single-run cases (default 10; '' for none)
  --ensemble LIST    ensemble member counts (default 1,2,3,4; '' for none)
  --skin S           run.neighbor_skin (default 0.3)
  --min-time S       seconds per case and loop (default 0.5)
  --equal F          largest ratio of the two CPUs' probe times for a round to count as equal (default 1.08)
  --quick            pass --quick to bench_step (a few steps per case: checks that the comparison runs)
Exit status 0, or 2 on bad arguments or a failed run (its stderr is printed).
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile


def parse_spec(spec):
    env = dict(os.environ)
    env.setdefault("OMP_PROC_BIND", "false")
    if "@" in spec:
        settings, binary = spec.split("@", 1)
        for item in settings.split(","):
            if "=" not in item:
                raise ValueError(f"'{item}' in '{spec}' is not NAME=VALUE")
            name, value = item.split("=", 1)
            env[name] = value
    else:
        binary = spec
    if not os.access(binary, os.X_OK):
        raise ValueError(f"'{binary}' is not an executable file")
    return binary, env


def run(binary, env, args):
    with tempfile.NamedTemporaryFile(suffix=".json") as tmp:
        p = subprocess.run([binary] + args + ["--json", tmp.name], env=env, capture_output=True, text=True)
        if p.returncode != 0:
            sys.stderr.write(p.stderr)
            raise RuntimeError(f"{binary} exited with status {p.returncode}")
        data = json.load(open(tmp.name))
    ctx = data["context"]
    # Per-CPU probe times ({"cpu0": us, "cpu1": us, ...}) at the start and the end of the run.
    probes = [list((ctx.get(k) or {}).values()) for k in ("cpu_us_per_step_at_start", "cpu_us_per_step_at_end")]
    spread = max((max(p) / min(p) for p in probes if p and min(p) > 0), default=float("inf"))
    figures = {}
    for c in data.get("cases", []):
        figures[f"{c['label']} (N = {c['n_particles']}, us/step)"] = ("time", c["us_per_step"])
    for e in data.get("ensemble", []):
        figures[f"ensemble K = {e['members']} (member-steps/s)"] = ("rate", e["member_steps_per_second"])
    return figures, spread


def quartiles(values):
    v = sorted(values)
    if len(v) == 1:
        return v[0], v[0], v[0]
    q = statistics.quantiles(v, n=4, method="inclusive")
    return q[0], statistics.median(v), q[2]


def main(argv):
    opts = {"--rounds": "10", "--threads": "2", "--n-per-side": "10", "--ensemble": "1,2,3,4", "--skin": "0.3",
            "--min-time": "0.5", "--equal": "1.08"}
    specs = []
    quick = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("-h", "--help"):
            print(__doc__)
            return 0
        if a == "--quick":
            quick = True
            i += 1
            continue
        if a in opts:
            if i + 1 >= len(argv):
                raise ValueError(f"{a} needs a value")
            opts[a] = argv[i + 1]
            i += 2
            continue
        if a.startswith("--"):
            raise ValueError(f"unknown option '{a}' (see --help)")
        specs.append(a)
        i += 1
    if len(specs) != 2:
        raise ValueError("give exactly two builds to compare, A and B (see --help)")
    rounds = int(opts["--rounds"])
    equal = float(opts["--equal"])
    if rounds < 1 or equal < 1.0:
        raise ValueError("--rounds must be at least 1 and --equal at least 1.0")
    args = [f"--kokkos-threads={int(opts['--threads'])}", "--skin", opts["--skin"], "--pair-list", "half",
            "--min-time", opts["--min-time"], "--n-per-side", opts["--n-per-side"], "--ensemble", opts["--ensemble"]]
    if quick:
        args.append("--quick")
    a, b = parse_spec(specs[0]), parse_spec(specs[1])
    speedups, equal_speedups, values = {}, {}, {}
    for r in range(rounds):
        order = [("A", a), ("B", b)] if r % 2 == 0 else [("B", b), ("A", a)]
        got = {}
        for name, (binary, env) in order:
            got[name] = run(binary, env, args)
        (fa, sa), (fb, sb) = got["A"], got["B"]
        both_equal = sa <= equal and sb <= equal
        for case, (kind, va) in fa.items():
            if case not in fb:
                continue
            vb = fb[case][1]
            s = va / vb if kind == "time" else vb / va
            speedups.setdefault(case, []).append(s)
            values.setdefault(case, ([], []))
            values[case][0].append(va)
            values[case][1].append(vb)
            if both_equal:
                equal_speedups.setdefault(case, []).append(s)
        print(f"round {r + 1}/{rounds}: CPU probe spread A {sa:.2f}, B {sb:.2f}{'' if both_equal else ' (unequal)'}",
              file=sys.stderr, flush=True)
    print(f"speed-up of B over A, per round (median [quartiles]); A = {specs[0]}, B = {specs[1]}")
    for case, s in speedups.items():
        q1, med, q3 = quartiles(s)
        line = f"  {case:44s} {med:6.3f} [{q1:.3f} {q3:.3f}] of {len(s)}"
        e = equal_speedups.get(case, [])
        if e:
            e1, em, e3 = quartiles(e)
            line += f";  equal CPUs {em:6.3f} [{e1:.3f} {e3:.3f}] of {len(e)}"
        else:
            line += ";  equal CPUs: no round"
        va, vb = values[case]
        line += f";  A median {statistics.median(va):.1f}, B median {statistics.median(vb):.1f}"
        print(line)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except (ValueError, RuntimeError) as err:
        print(f"compare.py: {err}", file=sys.stderr)
        sys.exit(2)
