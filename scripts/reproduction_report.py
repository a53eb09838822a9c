#!/usr/bin/env python3
"""Write docs/reproduction.md from a sweep and its analysis (run by scripts/reproduce.sh).

    python3 scripts/reproduction_report.py --analysis ANALYSIS.h5 --sweep SWEEP.h5 --figures DIR
        --out docs/reproduction.md [--wall SECONDS] [--command TEXT] [--log FILE]

The report lists the classes that ran, the fitted values with their uncertainties and goodness of fit, and
for each finding of the paper (Bierwisch & Polfer, "Scaling laws for implicit viscosities in SPH", section 4)
whether the sweep reproduces it, with the numbers. Figures are linked from DIR (relative to the report).
Runs under /usr/bin/python3 with Debian's numpy and h5py.
"""
import argparse
import datetime
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sphshear_io  # noqa: E402  (scripts/sphshear_io.py)


def attr(d, name, default=float("nan")):
    """An attribute from a dict of attributes (sphshear_io), or the default."""
    return d.get(name, default)


def text(obj, name, default=""):
    v = attr(obj, name, default)
    return v.decode() if isinstance(v, bytes) else str(v)


def fmt(v, digits=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}g}"


def pm(value, err, digits=3):
    return f"{fmt(value, digits)} ± {fmt(err, 2)}"


def deviation(value, err, target):
    """How far a fitted value lies from a target, in its standard errors and relative."""
    if not (math.isfinite(value) and math.isfinite(err) and err > 0):
        return float("nan"), (value - target) / target if target else float("nan")
    return (value - target) / err, (value - target) / target


def resting_pressures(sweep_path):
    """P_rest / Σ_stiff of every complete run file in the sweep's runs/ directory (empty if none is readable)."""
    import glob
    values = []
    for path in sorted(glob.glob(os.path.join(os.path.dirname(os.path.abspath(sweep_path)), "runs", "*.h5"))):
        try:
            with sphshear_io.RunFile(path) as f:
                if f.status != "complete":
                    continue
                p = f.parameters
                values.append(float(f.packing["resting_pressure"]) /
                              (float(p["eos_exponent"]) * float(p["B"])))
        except (OSError, KeyError, ValueError):  # not readable, or not a run file (SchemaError)
            continue
    return values


def duration(seconds):
    if seconds is None or not math.isfinite(seconds):
        return "n/a"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--analysis", required=True)
    ap.add_argument("--sweep", required=True)
    ap.add_argument("--figures", required=True, help="figure directory as linked from the report")
    ap.add_argument("--out", required=True)
    ap.add_argument("--wall", type=float, default=float("nan"), help="wall time of the sweep [s]")
    ap.add_argument("--command", default="bash scripts/reproduce.sh")
    ap.add_argument("--machine", default="")
    ap.add_argument("--note", default="", help="a paragraph added under the header (e.g. how the runs were made)")
    args = ap.parse_args()

    for path in (args.analysis, args.sweep):
        if not os.path.exists(path):
            sys.exit(f"reproduction_report: {path} does not exist")
    try:
        a = sphshear_io.AnalysisFile(args.analysis)
    except sphshear_io.SchemaError:
        sys.exit(f"reproduction_report: {args.analysis} is not an analysis file of `sphshear analyze`")
    try:
        s = sphshear_io.SweepFile(args.sweep)
    except sphshear_io.SchemaError as e:
        sys.exit(f"reproduction_report: {e}")

    pts = a.points()
    fits = a.fits()
    n = len(pts["Re"])
    tier = text(s.attrs, "tier", "?")
    classes_total = s.n_classes

    out = []
    w = out.append
    w("# Reproduction of the paper's scaling laws")
    w("")
    w("This report is generated; do not edit it by hand. It was produced by")
    w("")
    w(f"    {args.command}")
    w("")
    w(f"on {datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}"
      + (f" ({args.machine})" if args.machine else "") + f", from the `{tier}` tier of `inputs/paper-table1.toml`: "
      f"{n} of {classes_total} classes of equal (Re, Ma) (docs/sweep.md). Wall time of the sweep in this command: "
      f"{duration(args.wall)} (runs kept from an earlier start are not counted).")
    # The sweep file by its path relative to the working directory (the repository root for reproduce.sh),
    # never the absolute path of the machine that made the report.
    w(f"Sweep: `{os.path.relpath(text(a.attrs, 'source'))}`, {text(s.attrs, 'name', '?')} sweep, commit "
      f"{text(s.attrs, 'git_commit', 'not recorded')}.")
    w("")
    if args.note:
        w(args.note)
        w("")
    w("The paper is Bierwisch & Polfer, *Scaling laws for implicit viscosities in SPH*; its statements are quoted")
    w("by number (Eqs. 16-19, Figs. 1-4) and compared with the fits of `sphshear analyze` (docs/analysis.md),")
    w("whose uncertainties are standard errors scaled by the reduced chi2. The paper gives none.")
    w("")

    # ---- Per-class table ----
    w("## Classes")
    w("")
    seeds = "seeds" in pts
    if seeds:
        w("Each class is the mean over its seeds (`packing.seed`); its standard errors include the spread between "
          "seeds (docs/analysis.md). spread: the S_diss standard deviation between seeds over their rms "
          "within-run error (about 1 when the seeds differ by time-averaging noise only). drift: the largest "
          "\\|drift\\| of the class's runs in combined standard errors (above 4: not stationary).")
        w("")
    w("| class | Re | Ma | P_tot/Σ_stiff | ρ/ρ0 − 1 | S_diss/Σ_shear − 1 | S_kin/Σ_shear | S_pot/P_tot | Ma/Re^½ |"
      + (" seeds | spread | drift |" if seeds else ""))
    w("|---|---|---|---|---|---|---|---|---|" + ("---|---|---|" if seeds else ""))
    order = np.argsort(pts["x19"])
    for i in order:
        w(f"| {int(pts['class_id'][i])} | {fmt(pts['Re'][i])} | {fmt(pts['Ma'][i])} | "
          f"{pm(pts['P_norm'][i], pts['P_norm_stderr'][i])} | {pm(pts['rho_dev'][i], pts['rho_dev_stderr'][i])} | "
          f"{pm(pts['diss_dev'][i], pts['diss_dev_stderr'][i])} | {pm(pts['kin'][i], pts['kin_stderr'][i])} | "
          f"{pm(pts['pot_ratio'][i], pts['pot_ratio_stderr'][i])} | {fmt(pts['x19'][i])} |"
          + (f" {int(pts['seeds'][i])} | {fmt(pts['diss_spread'][i], 2)} | {fmt(pts['max_abs_drift'][i], 2)} |"
             if seeds else ""))
    w("")

    # ---- Fits ----
    def group(name):
        return fits.get(name)

    def param(g, name):
        return (attr(g, name), attr(g, name + "_stderr")) if g is not None else (float("nan"), float("nan"))

    def quality(g):
        if g is None:
            return "not fitted"
        return (f"{int(attr(g, 'n_points', 0))} points, chi2/dof = {fmt(attr(g, 'reduced_chi2'))}, "
                f"p = {fmt(attr(g, 'p_value'), 2)}" + ("" if int(attr(g, "converged", 1)) else ", NOT converged"))

    def note(law):
        return text(a.fits_attrs, "note_" + law, "")

    w("## Fitted values")
    w("")
    w("| law | parameter | sphshear | paper | fit |")
    w("|---|---|---|---|---|")
    g16, g17, g18, g19 = group("eq16"), group("eq17"), group("eq18"), group("eq19")
    k = param(g16, "k")
    w(f"| Eq. 16 | k | {pm(*k)} | 1 (linearised EOS) | {quality(g16)} {note('eq16')} |")
    ea, eb = param(g17, "a"), param(g17, "b")
    w(f"| Eq. 17 | a | {pm(*ea)} | – | {quality(g17)} {note('eq17')} |")
    w(f"| Eq. 17 | b | {pm(*eb)} | about 2 | |")
    mu, i0 = param(g18, "mu_s"), param(g18, "I0")
    w(f"| Eq. 18 | μ_s | {pm(*mu)} | plateau below J ≈ 1e-3 | {quality(g18)} {note('eq18')} |")
    w(f"| Eq. 18 | I0 | {pm(*i0)} | – | |")
    bi, bn, m, xc = param(g19, "beta_inert"), param(g19, "beta_int"), param(g19, "m_int"), param(g19, "x_c")
    w(f"| Eq. 19 | β_inert | {pm(*bi)} | – | {quality(g19)} {note('eq19')} |")
    w(f"| Eq. 19 | β_int | {pm(*bn)} | – | |")
    w(f"| Eq. 19 | m_int | {pm(*m)} | about 2/3 | |")
    w(f"| Eq. 19 | crossover x_c | {pm(*xc)} | about 3e-3 | |")
    th = group("threshold")
    thv = attr(th, "value") if th is not None else float("nan")
    w(f"| threshold | P_tot/Σ_stiff with S_diss within 0.5 % below | {fmt(thv)} "
      f"(between {fmt(attr(th, 'lower') if th is not None else float('nan'))} and "
      f"{fmt(attr(th, 'upper') if th is not None else float('nan'))}, {text(th, 'status') if th is not None else 'n/a'}) "
      f"| about 1e-3 | {int(attr(th, 'n_points', 0)) if th is not None else 0} points |")
    w("")

    # ---- Statements ----
    w("## The paper's findings, one by one")
    w("")

    def determined(p):
        """A fitted value with a finite error below 25 % of it: otherwise no verdict is drawn from it."""
        return math.isfinite(p[0]) and math.isfinite(p[1]) and p[1] < 0.25 * abs(p[0])

    def verdict(ok):
        return "**reproduced**" if ok is True else ("**refuted**" if ok is False else "**undecided**")

    # Eq. 16
    z, rel = deviation(k[0], k[1], 1.0)
    ok16 = None if not math.isfinite(z) else abs(z) <= 3.0
    w(f"1. *Eq. 16: the total pressure follows the density error linearly, P_tot/Σ_stiff = ρ/ρ0 − 1.* "
      f"{verdict(ok16)}: k = {pm(*k)}, {fmt(z, 2)} standard errors and {fmt(100 * rel, 2)} % from 1.")
    # Threshold: the statement is about the classes below 1e-3; where the band is left is reported beside it.
    statement2 = "2. *Below P_tot/Σ_stiff ≈ 1e-3 the dissipative stress is within 0.5 % of Σ_shear (xi = 23.9).* "
    where = ""
    if math.isfinite(thv) and thv > 0:
        where = (f" The band of 0.5 % is left at P_tot/Σ_stiff = {fmt(thv)} (status {text(th, 'status')}; "
                 f"lower {fmt(attr(th, 'lower'))}, upper {fmt(attr(th, 'upper'))}), {fmt(thv / 1e-3, 2)} times the "
                 f"paper's 1e-3" + (", within the factor 3 of a value read off a log-log plot." if 1 / 3 <= thv / 1e-3 <= 3
                                    else ", outside the factor 3 of a value read off a log-log plot."))
    elif th is not None:
        where = f" Threshold status {text(th, 'status')}."
    low = (pts["P_norm"] < 1e-3) & np.isfinite(pts["diss_dev"])
    if np.any(low):
        dev, err = pts["diss_dev"][low], pts["diss_dev_stderr"][low]
        outside = np.abs(dev) - 3.0 * err > 0.005   # outside the band by more than 3 standard errors
        inside = np.abs(dev) <= 0.005
        ok_t = False if np.any(outside) else (True if np.all(inside) else None)
        nlow = int(np.sum(low))
        w(statement2 + f"{verdict(ok_t)}: {nlow} {'class lies' if nlow == 1 else 'classes lie'} below 1e-3, with "
          f"S_diss/Σ_shear − 1 from "
          f"{fmt(float(dev.min()))} to {fmt(float(dev.max()))} (largest standard error {fmt(float(err.max()))})."
          + where)
    else:
        w(statement2 + f"{verdict(None)}: no class lies below P_tot/Σ_stiff = 1e-3." + where)
    # Eq. 17
    z, rel = deviation(eb[0], eb[1], 2.0)
    ok17 = None if not determined(eb) else abs(z) <= 3.0 or abs(rel) <= 0.15
    w(f"3. *Fig. 2 / Eq. 17: |S_kin|/Σ_shear grows as a power of Re/I with exponent about 2.* {verdict(ok17)}: "
      f"b = {pm(*eb)} ({fmt(z, 2)} standard errors, {fmt(100 * rel, 2)} % from 2).")
    # Eq. 18
    if g18 is not None and math.isfinite(mu[0]):
        J = pts["J"]
        ratio = pts["pot_ratio"]
        plateau = (J < 1e-3) & np.isfinite(ratio)
        rise = (J > 1e-2) & np.isfinite(ratio)
        desc = []
        if np.any(plateau):
            desc.append(f"below J = 1e-3, S_pot/P_tot = {fmt(float(np.mean(ratio[plateau])))} on average "
                        f"({int(np.sum(plateau))} classes)")
        if np.any(rise):
            desc.append(f"above J = 1e-2 it is {fmt(float(np.mean(ratio[rise])))} ({int(np.sum(rise))} classes)")
        ok18 = None
        if np.any(plateau) and np.any(rise):
            ok18 = bool(np.mean(ratio[rise]) > np.mean(ratio[plateau]))
        else:
            desc.append("the plateau (J < 1e-3) and the rise (J > 1e-2) are not both sampled")
        w(f"4. *Fig. 3 / Eq. 18: S_pot/P_tot is constant (μ_s) at low J = (Ma/I)² and rises towards 1 above "
          f"J ≈ 1e-3.* {verdict(ok18)}: μ_s = {pm(*mu)}, I0 = {pm(*i0)}; " + "; ".join(desc) + ".")
    else:
        w(f"4. *Fig. 3 / Eq. 18: S_pot/P_tot is constant at low J and rises above J ≈ 1e-3.* {verdict(None)}: "
          f"Eq. 18 was not fitted ({note('eq18') or 'too few usable points'}).")
    # Eq. 19
    if g19 is not None and math.isfinite(m[0]):
        zm, relm = deviation(m[0], m[1], 2.0 / 3.0)
        zc, relc = deviation(xc[0], xc[1], 3e-3)
        ok19 = None
        if determined(m) and determined(xc):
            ok19 = (abs(zm) <= 3.0 or abs(relm) <= 0.15) and (0.3 <= xc[0] / 3e-3 <= 3.0)
        w(f"5. *Fig. 4 / Eq. 19: two regimes, P_tot/Σ_stiff ∝ x² (inertial branch) at small x = Ma/Re^½ and ∝ "
          f"x^(2/3) (intermediate branch) at large x, crossing near x ≈ 3e-3.* {verdict(ok19)}: m_int = {pm(*m)} "
          f"({fmt(100 * relm, 2)} % from 2/3), crossover x_c = {pm(*xc)} ({fmt(xc[0] / 3e-3, 2)} times 3e-3).")
    else:
        w(f"5. *Fig. 4 / Eq. 19: two regimes and a crossover near x ≈ 3e-3.* {verdict(None)}: Eq. 19 was not "
          f"fitted ({note('eq19') or 'too few usable points'}).")
    w("")
    w("A finding counts as reproduced when the fitted value lies within 3 standard errors of the paper's value")
    w("or, for the approximate values (\"about\"), within 15 % (exponents) or a factor 3 (the crossover and the")
    w("threshold, which the paper reads off log-log plots), and as refuted (at this uncertainty) when it lies")
    w("outside. It is undecided when the value's standard error exceeds 25 % of it, or when the tier does not")
    w("sample the regime. The standard errors include the spread between seeds (docs/analysis.md).")
    w("")
    w("## Figures")
    w("")
    for i, cap in ((1, "ρ/ρ0 − 1 and S_diss/Σ_shear − 1 against P_tot/Σ_stiff (Eq. 16, threshold)"),
                   (2, "|S_kin|/Σ_shear against Re/I (Eq. 17)"),
                   (3, "S_pot/P_tot against (Ma/I)² (Eq. 18)"),
                   (4, "P_tot/Σ_stiff against Ma/Re^½ (Eq. 19)")):
        w(f"![Figure {i}: {cap}]({args.figures}/fig{i}.png)")
        w("")
        w(f"*Figure {i}: {cap}. Circles positive, triangles negative values; error bars are standard errors.*")
        vector = [f"[{ext.upper()}]({args.figures}/fig{i}.{ext})" for ext in ("pdf", "svg")
                  if os.path.exists(os.path.join(os.path.dirname(os.path.abspath(args.out)), args.figures,
                                                 f"fig{i}.{ext}"))]
        if vector:
            w(f"Also as {' and '.join(vector)}.")
        w("")
    w("## Caveats")
    w("")
    rest = resting_pressures(args.sweep)
    nonpositive = int(np.sum(pts["P_norm"] <= 0)) if "P_norm" in pts else 0
    if rest:
        w(f"- The packed start has a negative resting pressure: P_rest/Σ_stiff from {fmt(min(rest))} to "
          f"{fmt(max(rest))} over the {len(rest)} complete run files of the sweep (docs/physics.md, note 9). "
          + (f"{nonpositive} of the {n} classes end with P_tot ≤ 0 and drop out of Eqs. 18, 19 and the threshold, "
             "which biases the low-pressure end." if nonpositive > 0 else
             f"No class of this tier ends with P_tot ≤ 0, so none drops out of Eqs. 18, 19 or the threshold."))
    w(f"- The `{tier}` tier covers {n} of the 27 classes (docs/sweep.md): the low-Re, low-Ma corner of Table 1")
    w("  needs up to 3.3e9 steps per run and is only in the `complete` tier.")
    w("")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        f.write("\n".join(out))
    print(f"reproduction_report: wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
