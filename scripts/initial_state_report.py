"""The report of the initial-state study (`python3 scripts/initial_state_study.py report`).

Reads the run files that `initial_state_study.py run` made, adds the structure of their snapshots where a
file has none (`sphshear structure FILE --write`), and writes docs/initial-state.md with its figures
(docs/figures/initial-state-*.png, which the report shows, and the same figures as PDF and SVG beside them).
Every number in the report comes from the run files: averages and their
block-averaging standard errors over windows of strain from /timeseries (the same estimator as
src/engine/averaging.cpp), the drift between the halves of a window, the mean over seeds with the standard error of
src/engine/averaging.cpp's mean_over_seeds, and the structure (layer order, Q6) of /structure.
"""
import datetime
import math
import os
import subprocess

import numpy as np

import initial_state_study as study
import sphshear_io

DRIFT_LIMIT = 4.0      # kDriftLimit (src/io/run_record.hpp)
LAYERED_ORDER = 0.5    # kLayeredOrder (src/io/run_record.hpp)
XI_TARGET = 0.005      # the paper's calibration: S_diss within 0.5 % of Sigma_shear


# ---- Estimators (as src/engine/averaging.cpp) -----------------------------------------------------------------

def block_average(x):
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n == 0:
        return math.nan, math.nan
    mean = float(np.mean(x))
    if n < 2:
        return mean, math.nan

    def naive(b):
        return math.sqrt(np.var(b, ddof=1) / len(b))

    blocks = x.copy()
    best = naive(blocks)
    while len(blocks) >= 16:
        m = len(blocks) // 2
        blocks = 0.5 * (blocks[0:2 * m:2] + blocks[1:2 * m:2])
        best = max(best, naive(blocks))
    return mean, best


def drift(x):
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 16:
        return math.nan
    a, ea = block_average(x[:n // 2])
    b, eb = block_average(x[n // 2:])
    err = math.hypot(ea, eb)
    if err > 0:
        return (b - a) / err
    return math.nan if b == a else math.copysign(math.inf, b - a)


def ensemble_drift(series_list):
    """The drift of the mean over runs: sum over runs of (second-half mean - first-half mean) over the
    combined standard error of all those halves. It tests whether the seeds, together, still change across
    the window: a per-run |drift| above the limit happens by chance now and then, this one is calibrated for
    the whole start."""
    num, den = 0.0, 0.0
    for x in series_list:
        x = np.asarray(x, dtype=float)
        n = len(x)
        if n < 16:
            continue
        a, ea = block_average(x[:n // 2])
        b, eb = block_average(x[n // 2:])
        num += b - a
        den += ea * ea + eb * eb
    return num / math.sqrt(den) if den > 0 else math.nan


def mean_over_seeds(values, errors):
    v = [(a, e) for a, e in zip(values, errors) if math.isfinite(a)]
    n = len(v)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    vals = np.array([a for a, _ in v])
    errs = np.array([e for _, e in v])
    mean = float(np.mean(vals))
    within = math.sqrt(float(np.sum(errs ** 2))) / n
    if n == 1:
        return mean, within, math.nan, 1
    sd = float(np.std(vals, ddof=1))
    rms = math.sqrt(float(np.mean(errs ** 2)))
    return mean, max(sd / math.sqrt(n), within), (sd / rms if rms > 0 else math.nan), n


# ---- One run --------------------------------------------------------------------------------------------

QUANTITIES = ["S_diss", "S_pot", "S_kin", "P_tot"]


class Run:
    def __init__(self, path, exe):
        self.path = path
        with sphshear_io.RunFile(path) as f:
            need_structure = f.structure() is None
        if need_structure:
            subprocess.run([exe, "structure", path, "--write", "--kokkos-threads=1"], check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           env=dict(os.environ, OMP_PROC_BIND="false"))
        with sphshear_io.RunFile(path) as f:
            d = f.dimensionless
            self.Re, self.Ma = float(d["Re"]), float(d["Ma"])
            # S_kind / Sigma_shear (S = -sigma_xz) and P_tot / Sigma_stiff per sample
            series = f.stress_series(normalised=True)
            self.strain = series["strain"]
            self.series = {q: series[q] for q in QUANTITIES}
            st = f.structure()
            self.s_strain = st["strain"]
            self.layer = st["layer_order"]
            self.Q6 = st["Q6_global"]
            self.g_r = st["g_r"]
            self.r_max = float(st["r_max"])
            self.s = float(f.parameters["s"])
            self.total = float(f.parameters["total_strain"])
            self.packing = f.packing
            self.reached = float(self.strain[-1]) if len(self.strain) else 0.0

    def window(self, lo, hi):
        """Mean, error and drift of each quantity over strain [lo, hi], and the mean layer order and Q6 (NaN
        for a window beyond the strain the run reached)."""
        if hi > self.reached * (1 + 1e-9):
            nan = (math.nan, math.nan, math.nan)
            return {**{q: nan for q in QUANTITIES}, "layer": math.nan, "Q6": math.nan, "max_drift": math.nan,
                    "series": {q: np.array([]) for q in QUANTITIES}}
        sel = (self.strain >= lo * (1 - 1e-12)) & (self.strain <= hi * (1 + 1e-12))
        out = {}
        for q in QUANTITIES:
            x = self.series[q][sel]
            m, e = block_average(x)
            out[q] = (m, e, drift(x))
        ss = (self.s_strain >= lo * (1 - 1e-12)) & (self.s_strain <= hi * (1 + 1e-12))
        out["layer"] = float(np.mean(self.layer[ss])) if np.any(ss) else math.nan
        out["Q6"] = float(np.mean(self.Q6[ss])) if np.any(ss) else math.nan
        out["max_drift"] = max((abs(out[q][2]) for q in QUANTITIES if math.isfinite(out[q][2])), default=math.nan)
        out["series"] = {q: self.series[q][sel] for q in QUANTITIES}
        return out

    def memory_strain(self):
        """The strain from which on the layer order stays below LAYERED_ORDER (0 if it always was; inf if it
        never falls below)."""
        above = np.flatnonzero(self.layer >= LAYERED_ORDER)
        if len(above) == 0:
            return 0.0
        last = above[-1]
        if last == len(self.layer) - 1:
            return math.inf
        return float(self.s_strain[last + 1])


def arrangement(layer):
    if not math.isfinite(layer):
        return "unknown"
    return "layered" if layer >= LAYERED_ORDER else "disordered"


# ---- Report ----------------------------------------------------------------------------------------------

def fmt(v, d=3):
    if v is None or not math.isfinite(v):
        return "n/a" if v is None or math.isnan(v) else ("∞" if v > 0 else "-∞")
    return f"{v:.{d}g}"


def pm(m, e, d=3):
    return f"{fmt(m, d)} ± {fmt(e, 2)}"


PROTOCOLS = [
    # (name, pre-shear, measured strain): the window is [pre + T/2, pre + T]
    ("strain 50", 0.0, 50.0),
    ("pre-shear 50 + strain 50", 50.0, 50.0),
]


def protocols_for(strain):
    out = [p for p in PROTOCOLS if p[1] + p[2] <= strain + 1e-9]
    if strain > 100.0 + 1e-9:
        out.append((f"pre-shear {strain - 50:g} + strain 50", strain - 50.0, 50.0))
    return out


def load(args):
    runs = {}
    for name in study.CLASSES:
        for start, seed, stem, strain, kind, amp in study.runs_of(name):
            path = os.path.join(args.out, name, stem + ".h5")
            if not os.path.exists(path):
                continue
            try:
                with sphshear_io.RunFile(path) as f:
                    status = f.status
            except OSError:  # locked: a run still writing it
                continue
            # Complete runs, and runs stopped by a signal: those hold every sample up to where they were
            # stopped, and count up to that strain (Run.reached).
            if status != "complete" and not status.startswith("failed: interrupted"):
                continue
            runs[(name, start, seed)] = Run(path, args.exe)
    return runs


def figures(runs, figdir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(figdir, exist_ok=True)
    names = [n for n in study.CLASSES if any(k[0] == n for k in runs)]
    colours = {s[0]: c for s, c in zip(study.STARTS, ["k", "tab:blue", "tab:orange", "tab:green", "tab:red",
                                                         "tab:purple"])}
    files = []
    # S_diss/Sigma_shear - 1 and the layer order against strain, one column per class.
    fig, axes = plt.subplots(3, len(names), figsize=(3.6 * len(names), 8.4), squeeze=False, sharex="col")
    for c, name in enumerate(names):
        late = {0: [], 1: []}  # values after strain 10, for the y limits (the first windows can be far off)
        for (n, start, seed), r in sorted(runs.items()):
            if n != name:
                continue
            width = 5.0
            edges = np.arange(0.0, r.strain[-1] + 1e-9, width)
            mids, dv, pv = [], [], []
            for lo in edges[:-1]:
                sel = (r.strain >= lo) & (r.strain < lo + width)
                mids.append(lo + width / 2)
                dv.append(np.mean(r.series["S_diss"][sel]) - 1.0)
                pv.append(np.mean(r.series["S_pot"][sel]))
            late[0] += [v for m, v in zip(mids, dv) if m > 10]
            late[1] += [v for m, v in zip(mids, pv) if m > 10]
            kw = dict(color=colours[start], lw=0.9, alpha=0.8, label=start if seed == 1 else None)
            axes[0][c].plot(mids, dv, **kw)
            axes[1][c].plot(mids, pv, **kw)
            axes[2][c].plot(r.s_strain, r.layer, marker=".", ms=3, **kw)
        for row in (0, 1):
            if late[row]:
                lo, hi = min(late[row] + [0.0]), max(late[row] + [0.0])
                pad = 0.1 * (hi - lo) if hi > lo else 0.01
                axes[row][c].set_ylim(lo - pad, hi + pad)
        # The column's class, as a panel label (the figure's caption is in docs/initial-state.md).
        axes[0][c].set_title(f"class {name}: Re = {runs_any(runs, name).Re:.3g}, "
                             f"Ma = {runs_any(runs, name).Ma:.3g}", fontsize=9, loc="left")
        axes[0][c].axhline(0.0, color="grey", lw=0.5)
        axes[0][c].axhspan(-XI_TARGET, XI_TARGET, color="grey", alpha=0.15, lw=0,
                           label=r"within 0.5 % of $\Sigma_\mathrm{shear}$" if c == 0 else None)
        axes[2][c].axhline(LAYERED_ORDER, color="grey", lw=0.5, ls="--",
                           label=r"layered above $\psi = 0.5$" if c == 0 else None)
        axes[2][c].set_xlabel(r"strain $\dot\gamma t$")
    axes[0][0].set_ylabel(r"$S_\mathrm{diss}/\Sigma_\mathrm{shear} - 1$")
    axes[1][0].set_ylabel(r"$S_\mathrm{pot}/\Sigma_\mathrm{shear}$")
    axes[2][0].set_ylabel(r"layer order $\psi$")
    axes[0][0].legend(fontsize=7, loc="best", title="start (means over 5 strain units)", title_fontsize=7)
    axes[2][0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    files.append(save(fig, os.path.join(figdir, "initial-state-evolution")))
    plt.close(fig)
    # g(r) of the packed starts (seed 1) and of the sheared state at the end, class A or the first class.
    name = names[0]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True)
    for (n, start, seed), r in sorted(runs.items()):
        if n != name or seed != 1:
            continue
        bins = r.g_r.shape[1]
        rr = (np.arange(bins) + 0.5) * r.r_max / bins / r.s
        axes[0].plot(rr, r.g_r[0], color=colours[start], lw=0.9, label=start)
        axes[1].plot(rr, r.g_r[-1], color=colours[start], lw=0.9, label=start)
    # Panel labels (the figure's caption is in docs/initial-state.md).
    axes[0].set_title("packed start, strain 0", fontsize=9, loc="left")
    axes[1].set_title(f"end of the run, class {name}", fontsize=9, loc="left")
    for ax in axes:
        ax.set_xlabel(r"pair distance $r/s$")
    axes[0].set_ylabel(r"pair correlation $g(r)$")
    axes[0].legend(fontsize=7, title="start (seed 1)", title_fontsize=7)
    fig.tight_layout()
    files.append(save(fig, os.path.join(figdir, "initial-state-gr")))
    plt.close(fig)
    return files


def save(fig, stem):
    """Writes STEM.png (200 dpi, the one the report shows), STEM.pdf and STEM.svg; returns the PNG's path."""
    return sphshear_io.write_figure(fig, stem, ("png", "pdf", "svg"), 200)[0]


def runs_any(runs, name):
    return next(r for k, r in runs.items() if k[0] == name)


def report(args):
    runs = load(args)
    if not runs:
        raise SystemExit(f"initial_state_study report: no complete run files under {args.out}")
    figs = figures(runs, args.figures)
    docdir = os.path.dirname(os.path.abspath(args.doc))
    out = []
    w = out.append
    names = [n for n in study.CLASSES if any(k[0] == n for k in runs)]
    w("# The initial state: does a sheared cell forget how it started?\n")
    w("This report is generated; do not edit it by hand. It was produced by\n")
    w("    python3 scripts/initial_state_study.py run")
    w("    python3 scripts/initial_state_study.py report\n")
    w(f"on {datetime.datetime.utcnow():%Y-%m-%d %H:%M} UTC from {len(runs)} run files "
      f"({', '.join(f'class {n}: {sum(1 for k in runs if k[0] == n)}' for n in names)}).\n")
    w(STUDY_TEXT)
    missing = [n for n in study.CLASSES if n not in names]
    if missing:
        w("Classes of the study script without complete runs yet (not in this report): "
          + ", ".join(f"{n} (Re = {1000.0 * study.CLASSES[n]['shear_rate'] * study.CLASSES[n]['spacing'] ** 2 / study.CLASSES[n]['eta0']:.3g})"
                      for n in missing) + ".\n")
    # Classes.
    w("## Classes and starts\n")
    w("| class | Re | Ma | sweep class (docs/reproduction.md) | s, shear rate, eta0, B | strain run |")
    w("|---|---|---|---|---|---|")
    for n in names:
        c = study.CLASSES[n]
        r = runs_any(runs, n)
        longer = ", ".join(f"{s} to {v:g}" for s, v in c.get("long_starts", {}).items())
        w(f"| {n} | {r.Re:.3g} | {r.Ma:.3g} | {c['sweep_class']} | {c['spacing']:g} m, {c['shear_rate']:g} 1/s, "
          f"{c['eta0']:g} Pa s, {c['B']:g} Pa | {c['strain']:g}{' (' + longer + ')' if longer else ''} |")
    w("")
    w("Starts (each packed, then sheared; `packing.start`, `packing.perturbation`): the perfect lattice "
      "(deterministic, one run), the lattice perturbed by 0.05, 0.2 (the sweep's protocol until now), 0.35 "
      "and 0.5 s, and uniform random positions, five seeds each (`packing.seed` 1-5).\n")
    # Packed starts.
    w("## The packed starts\n")
    w("Structure of the packed state before the shear (strain 0; mean over the seeds, range in brackets). "
      "A layer order near 1 or a Q6 near the simple-cubic 0.354 means that the packing has returned close to "
      "the lattice; a disordered state of N = 1000 has layer order about 0.06 and Q6 about 0.03 "
      "(docs/physics.md §11).\n")
    w("| class | start | packing steps | resting P_tot/Σ_stiff | layer order | Q6 |")
    w("|---|---|---|---|---|---|")
    n0 = names[0]
    for start, _, _ in study.STARTS:
        rs = [r for k, r in runs.items() if k[0] == n0 and k[1] == start]
        if not rs:
            continue
        lay = [r.layer[0] for r in rs]
        q6 = [r.Q6[0] for r in rs]
        steps = [int(r.packing["steps"]) for r in rs]
        sig = study.CLASSES[n0]["B"] * 7.0
        pr = [float(r.packing["resting_pressure"]) / sig for r in rs]
        w(f"| {n0} | {start} | {int(np.mean(steps))} [{min(steps)}, {max(steps)}] | {np.mean(pr):.3g} | "
          f"{np.mean(lay):.3f} [{min(lay):.3f}, {max(lay):.3f}] | {np.mean(q6):.3f} [{min(q6):.3f}, {max(q6):.3f}] |")
    w("")
    w("The packed state is the same for every class (packing runs in units of s, docs/physics.md §6); "
      "only class " + n0 + " is listed.\n")
    # Memory.
    w("## How long the start is remembered\n")
    w("The strain from which on a run's layer order stays below 0.5 (structure samples every 5 strain units; "
      "0: never layered, ∞: still layered at the end), per start: mean over seeds [range].\n")
    w("| class | " + " | ".join(s[0] for s in study.STARTS) + " |")
    w("|---|" + "---|" * len(study.STARTS))
    for n in names:
        cells = []
        for start, _, _ in study.STARTS:
            ms = [r.memory_strain() for k, r in runs.items() if k[0] == n and k[1] == start]
            if not ms:
                cells.append("–")
                continue
            fin = [m for m in ms if math.isfinite(m)]
            inf = len(ms) - len(fin)
            txt = f"{np.mean(fin):.0f} [{min(fin):.0f}, {max(fin):.0f}]" if fin else ""
            if inf:
                txt += (", " if txt else "") + f"{inf} of {len(ms)} still layered"
            cells.append(txt)
        w(f"| {n} | " + " | ".join(cells) + " |")
    w("")
    # Protocol tables.
    w("## Results by protocol, start and class\n")
    w("A protocol is a pre-shear P (run and discarded) and a measured strain T averaged over its second half: "
      "the window [P + T/2, P + T] of the same trajectory. Per start: the mean over its seeds with the "
      "standard error of `mean_over_seeds` (it includes the spread between seeds), the spread (standard "
      "deviation between seeds over the rms within-run error: about 1 when seeds differ by noise only), the "
      "drift of the mean over seeds (the largest over S_diss, S_pot, S_kin and P_tot of the summed change "
      "between the halves of the window in units of its combined standard error; a stationary start gives "
      "values of order 1), how many seeds' runs drift by more than the run limit of 4 on their own, and how "
      "many of the seeds are layered over the window.\n")
    verdicts = {}
    for n in names:
        strain = max(r.reached for k, r in runs.items() if k[0] == n)  # the longest run of the class
        for pname, pre, T in protocols_for(strain):
            lo, hi = pre + T / 2, pre + T
            w(f"### Class {n}, {pname} (window {lo:g}..{hi:g})\n")
            w("| start | seeds | S_diss/Σ_shear − 1 | spread | S_pot/Σ_shear | S_kin/Σ_shear | P_tot/Σ_stiff | "
              "spread | drift of the mean | runs drifting | layered |")
            w("|---|---|---|---|---|---|---|---|---|---|---|")
            per_start = {}
            for start, _, _ in study.STARTS:
                rs = [r for k, r in sorted(runs.items()) if k[0] == n and k[1] == start]
                if not rs:
                    continue
                ws = [x for x in (r.window(lo, hi) for r in rs) if math.isfinite(x["S_diss"][0])]
                if not ws:
                    continue
                agg = {}
                for q in QUANTITIES:
                    agg[q] = mean_over_seeds([x[q][0] for x in ws], [x[q][1] for x in ws])
                ed = {q: ensemble_drift([x["series"][q] for x in ws]) for q in QUANTITIES}
                md = max((abs(v) for v in ed.values() if math.isfinite(v)), default=math.nan)
                drifting = sum(1 for x in ws if math.isfinite(x["max_drift"]) and x["max_drift"] > DRIFT_LIMIT)
                lay = sum(1 for x in ws if arrangement(x["layer"]) == "layered")
                per_start[start] = (agg, md, lay, len(ws), ws)
                d = agg["S_diss"]
                p = agg["P_tot"]
                w(f"| {start} | {len(ws)} | {pm(d[0] - 1.0, d[1])} | {fmt(d[2], 2)} | {pm(*agg['S_pot'][:2])} | "
                  f"{pm(*agg['S_kin'][:2])} | {pm(p[0], p[1])} | {fmt(p[2], 2)} | {fmt(md, 2)} | "
                  f"{drifting}/{len(ws)} | {lay}/{len(ws)} |")
            w("")
            verdicts[(n, pname)] = per_start
    # Per-run detail of the sweep protocol.
    w("## Every run, protocol strain 50 (window 25..50)\n")
    w("| class | start | seed | S_diss/Σ_shear − 1 | S_pot/Σ_shear | P_tot/Σ_stiff | max drift | layer order | Q6 |")
    w("|---|---|---|---|---|---|---|---|---|")
    for (n, start, seed), r in sorted(runs.items(), key=lambda kv: (names.index(kv[0][0]),
                                                                    [s[0] for s in study.STARTS].index(kv[0][1]),
                                                                    kv[0][2])):
        x = r.window(25.0, 50.0)
        w(f"| {n} | {start} | {seed} | {pm(x['S_diss'][0] - 1, x['S_diss'][1])} | {pm(*x['S_pot'][:2])} | "
          f"{pm(*x['P_tot'][:2])} | {fmt(x['max_drift'], 2)} | {fmt(x['layer'], 3)} | {fmt(x['Q6'], 3)} |")
    w("")
    # Long windows: evolution for the long class runs.
    w("## Windows of strain along the runs\n")
    w("Mean over the seeds of each start, in windows of 25 strain units (S_diss/Σ_shear − 1 and, in brackets, "
      "the layer order).\n")
    for n in names:
        strain = max(r.reached for k, r in runs.items() if k[0] == n)  # the longest run of the class
        edges = np.arange(0.0, strain + 1e-9, 25.0)
        w(f"**Class {n}**\n")
        w("| start | " + " | ".join(f"{a:g}-{a + 25:g}" for a in edges[:-1]) + " |")
        w("|---|" + "---|" * (len(edges) - 1))
        for start, _, _ in study.STARTS:
            rs = [r for k, r in runs.items() if k[0] == n and k[1] == start]
            if not rs:
                continue
            cells = []
            for a in edges[:-1]:
                ws = [x for x in (r.window(a, a + 25.0) for r in rs) if math.isfinite(x["S_diss"][0])]
                if not ws:
                    cells.append("–")
                    continue
                d = np.mean([x["S_diss"][0] for x in ws]) - 1.0
                lay = np.mean([x["layer"] for x in ws])
                cells.append(f"{d:+.4f} ({lay:.2f})" + (f" [{len(ws)}]" if len(ws) < len(rs) else ""))
            w(f"| {start} | " + " | ".join(cells) + " |")
        w("")
    # Branches: the runs of a class grouped by their arrangement over a window.
    w("## The branches\n")
    w("All runs of a class, every start, grouped by the arrangement over the window (layered: layer order "
      "at least 0.5), each group combined by `mean_over_seeds`; the layer order separates the groups, Q6 is "
      "given beside it.\n")
    w("| class | window | arrangement | runs | S_diss/Σ_shear − 1 | S_pot/Σ_shear | S_kin/Σ_shear | P_tot/Σ_stiff | "
      "layer order | Q6 |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    for n in names:
        strain = max(r.reached for k, r in runs.items() if k[0] == n)  # the longest run of the class
        for lo, hi in sorted({(25.0, 50.0), (strain - 25.0, strain)}):
            groups = {}
            for k, r in runs.items():
                if k[0] != n:
                    continue
                x = r.window(lo, hi)
                if math.isfinite(x["S_diss"][0]):
                    groups.setdefault(arrangement(x["layer"]), []).append(x)
            for arr in ("layered", "disordered"):
                xs = groups.get(arr, [])
                if not xs:
                    continue
                agg = {q: mean_over_seeds([x[q][0] for x in xs], [x[q][1] for x in xs]) for q in QUANTITIES}
                w(f"| {n} | {lo:g}..{hi:g} | {arr} | {len(xs)} | {pm(agg['S_diss'][0] - 1, agg['S_diss'][1])} | "
                  f"{pm(*agg['S_pot'][:2])} | {pm(*agg['S_kin'][:2])} | {pm(*agg['P_tot'][:2])} | "
                  f"{np.mean([x['layer'] for x in xs]):.3f} | {np.mean([x['Q6'] for x in xs]):.3f} |")
    w("")
    # Figures.
    w("## Figures\n")
    for path in figs:
        rel = os.path.relpath(path, docdir)
        base = os.path.basename(path)
        caption = {
            "initial-state-evolution.png": "S_diss/Σ_shear − 1 and S_pot/Σ_shear (means over windows of 5 strain "
                                           "units) and the layer order against strain, every run; colour: start "
                                           "(grey band: within 0.5 % of Σ_shear; dashed: layer order 0.5)",
            "initial-state-gr.png": "g(r) of the packed starts (seed 1) and at the end of the run",
        }[base]
        w(f"![{caption}]({rel})\n")
        w(f"*{caption}.*\n")
    # How often the run limit fires on runs that the ensemble calls stationary.
    n_runs, over3, over4 = 0, 0, 0
    for (n, pname), per_start in verdicts.items():
        for start, (agg, md, lay, nseeds, ws) in per_start.items():
            if not (math.isfinite(md) and md <= DRIFT_LIMIT and lay == 0):
                continue
            for x in ws:
                if math.isfinite(x["max_drift"]):
                    n_runs += 1
                    over3 += x["max_drift"] > 3.0
                    over4 += x["max_drift"] > 4.0
    w("## The drift limit of a single run\n")
    w(f"Of the {n_runs} run windows above whose start is stationary as a whole (drift of the mean at most 4) "
      f"and disordered, {over3} have a largest |drift| of the four quantities above 3 and {over4} above 4. "
      "`sphshear run` therefore warns above 4 (`kDriftLimit`, docs/physics.md §8).\n")
    w(CONCLUSION_HEADER)
    w(conclusions(verdicts, runs, names))
    text = "\n".join(out) + "\n"
    with open(args.doc, "w") as f:
        f.write(text)
    print(f"[study] wrote {args.doc} and {len(figs)} figures", flush=True)


STUDY_TEXT = """A sheared SPH cell can remember the arrangement it started from: seeds of one class of Table 1 that differ
only in their packed start can differ by many times their stated errors, and settle on different branches.
This study shears classes spanning high, middle and low P_tot/Σ_stiff from six kinds of start, five seeds
each, one long run per (class, start, seed), and reads every protocol a study could use off the same
trajectories. It records the structure of the state every 5 strain units (docs/physics.md §11: the layer
order ψ of planes of constant x, and the global bond order Q6); a run is *layered* over a window when its mean
ψ there is at least 0.5. The run files go to `study-initial-state/` (a class's runs are one `sphshear
ensemble`); the repository keeps only this report and its figures.
"""

CONCLUSION_HEADER = "## Conclusions\n"


def conclusions(verdicts, runs, names):
    """Data-driven statements: for each class and protocol, which starts give stationary (max drift <= 3),
    seed-independent (spread <= 3 in S_diss and P_tot) and layer-free states, and whether the starts agree."""
    lines = []
    for (n, pname), per_start in verdicts.items():
        good = []
        for start, (agg, md, lay, nseeds, ws) in per_start.items():
            if nseeds < 2:
                continue
            stationary = math.isfinite(md) and md <= DRIFT_LIMIT
            seed_indep = all(math.isfinite(agg[q][2]) and agg[q][2] <= 3.0 for q in ("S_diss", "P_tot"))
            if stationary and seed_indep and lay == 0:
                good.append(start)
        d = {s: per_start[s][0]["S_diss"] for s in good}
        if len(good) >= 2:
            vals = [d[s][0] for s in good]
            errs = [d[s][1] for s in good]
            spread = (max(vals) - min(vals)) / max(1e-300, math.sqrt(max(errs) ** 2 + min(errs) ** 2))
            agree = f"their S_diss/Σ_shear − 1 span {min(vals) - 1:+.4f} .. {max(vals) - 1:+.4f} " \
                    f"({spread:.1f} combined standard errors)"
        else:
            agree = ""
        calib = ""
        if "random" in per_start:
            agg = per_start["random"][0]
            dv, de = agg["S_diss"][0] - 1.0, agg["S_diss"][1]
            calib = (f" Random start: S_diss/Σ_shear − 1 = {dv:+.4f} ± {de:.4f} at P_tot/Σ_stiff = "
                     f"{agg['P_tot'][0]:.3g}, {'within' if abs(dv) <= XI_TARGET else 'outside'} 0.5 % of Σ_shear.")
        lines.append(f"- Class {n}, {pname}: starts with stationary, seed-independent, disordered states: "
                     f"{', '.join(good) if good else 'none'}" + (f"; {agree}" if agree else "") + "." + calib)
    # The protocol: the cheapest one under which the random start is good in every class studied.
    def good(n, pname, start):
        per_start = verdicts.get((n, pname), {})
        if start not in per_start:
            return False
        agg, md, lay, nseeds, ws = per_start[start]
        return (nseeds >= 2 and math.isfinite(md) and md <= DRIFT_LIMIT and lay == 0
                and all(math.isfinite(agg[q][2]) and agg[q][2] <= 3.0 for q in ("S_diss", "P_tot")))
    def agreement(pname):
        """How far the random start's S_diss and P_tot lie from those of the other good starts, in combined
        standard errors (the largest over classes and starts)."""
        worst, others = 0.0, 0
        for n in names:
            per_start = verdicts.get((n, pname), {})
            if "random" not in per_start:
                continue
            ra = per_start["random"][0]
            for start in per_start:
                if start == "random" or not good(n, pname, start):
                    continue
                others += 1
                oa = per_start[start][0]
                for q in ("S_diss", "P_tot"):
                    err = math.hypot(ra[q][1], oa[q][1])
                    if err > 0:
                        worst = max(worst, abs(ra[q][0] - oa[q][0]) / err)
        if not others:
            return ""
        return (f"; its S_diss and P_tot lie within {worst:.1f} combined standard errors of those of the "
                f"{others} other (class, start) pairs that are good under the same protocol")

    chosen = None
    for pname, pre, T in PROTOCOLS:
        if all(good(n, pname, "random") for n in names if (n, pname) in verdicts):
            chosen = (pname, pre, T)
            break
    lines.append("")
    lines.append("**Protocol.** " + (
        f"The random start with the protocol '{chosen[0]}' gives, in every class studied, a state that is "
        "disordered from the start, stationary over the window (the drift of the mean over seeds at most 4) "
        "and the same for every seed (spread of S_diss and P_tot at most 3)" + agreement(chosen[0]) + ". "
        "It is the protocol of the embedded "
        "default and of inputs/paper-table1.toml (`packing.start = \"random\"`"
        + (f", `shear.pre_strain = {chosen[1]:g}`" if chosen[1] > 0 else ", no pre-shear") + ")."
        if chosen else
        "No protocol studied gives good states from the random start in every class; see the classes above."))
    if chosen:
        low = []
        for n in names:
            per_start = verdicts.get((n, chosen[0]), {})
            if "random" not in per_start:
                continue
            agg = per_start["random"][0]
            low.append((n, agg["P_tot"][0], agg["S_diss"][0] - 1.0, agg["S_diss"][1]))
        lines.append("")
        lines.append("**The paper's calibration** (S_diss within 0.5 % of Σ_shear below P_tot/Σ_stiff ≈ 1e-3 with "
                     "xi = 23.9), under that protocol: " + "; ".join(
                         f"class {n}: P_tot/Σ_stiff = {p:.3g}, S_diss/Σ_shear − 1 = {d:+.4f} ± {e:.4f} "
                         f"({'within' if abs(d) <= XI_TARGET else 'outside'} 0.5 %"
                         f"{', below 1e-3' if p < 1e-3 else ', above 1e-3'})" for n, p, d, e in low) + ".")
    return "\n".join(lines) + "\n"
