#!/usr/bin/env python3
"""Draw the paper's Figures 1-4 (Bierwisch & Polfer, section 4) from an analysis file of `sphshear analyze`.

    python3 scripts/plot_figures.py ANALYSIS.h5 [--out DIR] [--formats png,pdf,svg] [--dpi 200]

Writes DIR/fig1.png ... DIR/fig4.png, and the same figures as PDF and SVG (fig1.pdf, fig1.svg, ...; DIR
defaults to the current directory; --formats chooses among png, pdf, svg):

  fig1  rho/rho0 - 1 (squares) and S_diss/Sigma_shear - 1 (circles, triangles) vs P_tot/Sigma_stiff;
        Eq. 16 (rho/rho0 - 1 = (P_tot/Sigma_stiff)/k) and the 0.5 % threshold of S_diss (dotted)
  fig2  |S_kin/Sigma_shear| vs Re/I; Eq. 17, a (Re/I)^b
  fig3  S_pot/P_tot vs J = (Ma/I)^2 = P_tot/Sigma_stiff; Eq. 18, mu_s + (1 - mu_s)/(I0/J + 1)
  fig4  P_tot/Sigma_stiff vs Ma/Re^(1/2); Eq. 19, ((beta_inert x^2)^-1 + (beta_int x^m_int)^-1)^-1, and
        its crossover x_c

Each class is the mean over its seeds; where the file has the seeds behind it (/seed_points), each seed's own
value is drawn too, as a small grey dot (x and y of that run), so that the scatter between seeds is visible.
All axes are logarithmic. As in the paper, values are plotted as absolute values: filled circles (or filled
squares) are positive values, open triangles (or open squares) negative ones. Error bars are the standard
errors of the file. A curve is drawn only when its /fits group is present. Points whose x or y is not
finite, or whose x is not positive, or whose y is 0, cannot go on the log axes: they are skipped and counted
in the summary printed at the end. The figures carry no title (their captions are in the documents that show
them); each fitted curve's legend entry names its law and gives the fitted values, their standard errors and
chi2/dof. PDF and SVG are written without a date, so the same analysis file gives the same files.

Runs under /usr/bin/python3 with Debian's numpy, matplotlib (Agg backend) and h5py.
"""
import argparse
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sphshear_io  # noqa: E402  (scripts/sphshear_io.py)

POINT_DATASETS = ["Re", "Ma", "rho_dev", "P_norm", "diss_dev", "kin", "Re_over_I", "pot_ratio", "J", "x19"]
WITH_STDERR = ["rho_dev", "P_norm", "diss_dev", "kin", "Re_over_I", "pot_ratio", "J"]

# Axis labels (mathtext).
L_P = r"$P_\mathrm{tot}/\Sigma_\mathrm{stiff}$"
L_RHO = r"$\rho/\rho_0 - 1$"
L_DISS = r"$S_\mathrm{diss}/\Sigma_\mathrm{shear} - 1$"
L_KIN = r"$|S_\mathrm{kin}/\Sigma_\mathrm{shear}|$"
L_REI = r"$\mathrm{Re}/I$"
L_POT = r"$S_\mathrm{pot}/P_\mathrm{tot}$"
L_J = r"$J = (\mathrm{Ma}/I)^2 = P_\mathrm{tot}/\Sigma_\mathrm{stiff}$"
L_X19 = r"$\mathrm{Ma}/\mathrm{Re}^{1/2}$"


class Summary:
    """Counts, per figure and series, of the points drawn and skipped."""

    def __init__(self):
        self.rows = []
        self.notes = []

    def add(self, fig, series, n_total, n_pos, n_neg, skipped):
        self.rows.append((fig, series, n_total, n_pos, n_neg, skipped))

    def note(self, text):
        self.notes.append(text)

    def print(self, out=sys.stdout):
        print(f"{'figure':<6} {'series':<26} {'points':>6} {'drawn':>6} {'>0':>4} {'<0':>4}  skipped", file=out)
        total_skipped = 0
        for fig, series, n, n_pos, n_neg, skipped in self.rows:
            s = ", ".join(f"{v} {k}" for k, v in skipped.items() if v) or "-"
            total_skipped += sum(skipped.values())
            print(f"{fig:<6} {series:<26} {n:>6} {n_pos + n_neg:>6} {n_pos:>4} {n_neg:>4}  {s}", file=out)
        print(f"skipped in all: {total_skipped} (point, series) pairs", file=out)
        for t in self.notes:
            print(t, file=out)


def read_analysis(path):
    """Returns (points: dict name -> float array, fits: dict group -> dict attrs, attrs, n)."""
    try:
        f = sphshear_io.AnalysisFile(path)
    except sphshear_io.SchemaError as e:
        raise SystemExit(str(e))
    with f:
        if "points" not in f.h5:
            raise SystemExit(f"{path}: no /points group (is this an analysis file of `sphshear analyze`?)")
        raw = f.points()
        lengths = {k: v.shape[0] for k, v in raw.items()}
        n = max(lengths.values()) if lengths else 0
        points, missing = {}, []
        for name in POINT_DATASETS + [w + "_stderr" for w in WITH_STDERR] + ["class_id"]:
            if name in raw:
                v = np.asarray(raw[name], dtype=np.float64).reshape(-1)
                if v.shape[0] != n:
                    raise SystemExit(f"{path}: /points/{name} has {v.shape[0]} rows, others {n}")
                points[name] = v
            else:
                missing.append(name)
                points[name] = np.full(n, np.nan)
        seeds = None
        sp = f.seed_points()
        if sp is not None and "class_id" in sp:
            seeds = {name: np.asarray(sp[name], dtype=np.float64).reshape(-1)
                     for name in POINT_DATASETS if name in sp}
        points["__seeds"] = seeds
        fits = f.fits()
        attrs = f.attrs
    if missing:
        print(f"warning: {path}: /points lacks {', '.join(missing)} (treated as NaN)", file=sys.stderr)
    return points, fits, attrs, n


def fnum(v, digits=3):
    """A number for a legend: 3 significant digits, NaN as 'nan'."""
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return "nan"
    return f"{v:.{digits}g}"


# The fitted parameters' symbols in legends (mathtext).
SYMBOLS = {"k": r"$k$", "a": r"$a$", "b": r"$b$", "mu_s": r"$\mu_s$", "I0": r"$I_0$",
           "beta_inert": r"$\beta_\mathrm{inert}$", "beta_int": r"$\beta_\mathrm{int}$",
           "m_int": r"$m_\mathrm{int}$", "x_c": r"$x_c$"}


def pm(fit, name, label=None):
    v, e = fit.get(name), fit.get(name + "_stderr")
    label = label or SYMBOLS.get(name, name)
    if e is None or not isinstance(e, (int, float)) or not math.isfinite(e):
        return f"{label} = {fnum(v)}"
    return f"{label} = {fnum(v)} ± {fnum(e, 2)}"


def gof(fit):
    chi2, dof = fit.get("chi2"), fit.get("dof")
    if chi2 is None or dof is None:
        return ""
    return rf"$\chi^2$/dof = {fnum(chi2)}/{int(dof)}"


def fit_params(fits, group, names, summary, fig):
    """The parameters of /fits/<group> as floats, or None (and a note) when the group is missing or a
    parameter is missing or not finite: then no curve is drawn."""
    fit = fits.get(group)
    if fit is None:
        return None
    vals = [fit.get(n) for n in names]
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
        summary.note(f"{fig}: /fits/{group} present but {', '.join(names)} not all finite: no curve")
        return None
    return vals


def usable(x, y):
    """Masks of the points that can go on log-log axes, and the reasons for the others."""
    fin = np.isfinite(x) & np.isfinite(y)
    skipped = {
        "non-finite": int(np.sum(~fin)),
        "x <= 0": int(np.sum(fin & (x <= 0))),
        "y = 0": int(np.sum(fin & (x > 0) & (y == 0))),
    }
    ok = fin & (x > 0) & (y != 0)
    return ok, skipped


def log_errors(v, err):
    """Asymmetric error bars for |v| on a log axis: the lower bar is capped at 90 % of the value, so a bar
    larger than its value does not reach 0 (which a log axis cannot show)."""
    a = np.abs(v)
    e = np.where(np.isfinite(err) & (err > 0), err, 0.0)
    return np.vstack([np.minimum(e, 0.9 * a), e])


def scatter_signed(ax, summary, fig, series, x, xerr, y, yerr, color, pos_marker="o", neg_marker="^",
                   pos_label=None, neg_label=None, size=5):
    """Draws |y| vs x: filled pos_marker where y > 0, open neg_marker where y < 0. Returns the x values drawn."""
    ok, skipped = usable(x, y)
    summary.add(fig, series, len(x), int(np.sum(ok & (y > 0))), int(np.sum(ok & (y < 0))), skipped)
    for sel, marker, label, filled in ((ok & (y > 0), pos_marker, pos_label, True),
                                       (ok & (y < 0), neg_marker, neg_label, False)):
        if not np.any(sel):
            continue
        xe = log_errors(x[sel], xerr[sel]) if xerr is not None else None
        ax.errorbar(x[sel], np.abs(y[sel]), yerr=log_errors(y[sel], yerr[sel]), xerr=xe, fmt=marker,
                    ms=size, color=color, mfc=color if filled else "white", mec=color, ecolor=color,
                    elinewidth=0.8, capsize=2, alpha=0.9, label=label, zorder=3)
    return x[ok]


def seed_dots(ax, p, xname, yname):
    """Each seed's |y| against x, as small grey dots behind the class points (nothing without seeds)."""
    seeds = p.get("__seeds")
    if not seeds or xname not in seeds or yname not in seeds:
        return
    x, y = seeds[xname], seeds[yname]
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y != 0)
    if np.any(ok):
        ax.plot(x[ok], np.abs(y[ok]), ".", ms=3.5, color="0.55", alpha=0.8, zorder=2.5, label="seeds (each run)")


def curve_x(xs, extra=()):
    """A log-spaced grid over the drawn x values (and any extra x to include), half a decade wider."""
    vals = [v for v in list(xs) + list(extra) if np.isfinite(v) and v > 0]
    if not vals:
        return None
    lo, hi = min(vals), max(vals)
    return np.logspace(math.log10(lo) - 0.25, math.log10(hi) + 0.25, 300)


def decade_ticks(ax):
    """On an axis spanning less than two labelled decades, widens the limits to whole decades, so that the
    log axis has at least two labelled ticks."""
    for get, set_ in ((ax.get_xlim, ax.set_xlim), (ax.get_ylim, ax.set_ylim)):
        lo, hi = get()
        if not (lo > 0 and hi > lo and math.isfinite(hi)):
            continue
        if math.floor(math.log10(hi)) - math.ceil(math.log10(lo)) < 1:
            set_(10 ** math.floor(math.log10(lo)), 10 ** math.ceil(math.log10(hi)))


def finish(ax, out):
    """Grid, legend below the axes, and the figure written as out = (stem, formats, dpi)."""
    decade_ticks(ax)
    ax.grid(True, which="major", lw=0.4, alpha=0.5)
    ax.grid(True, which="minor", lw=0.2, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        # Below the axes, so that it never hides a point.
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7.5, frameon=False,
                  handlelength=2.2, columnspacing=1.5)
    stem, formats, dpi = out
    paths = sphshear_io.write_figure(ax.figure, stem, formats, dpi, bbox_inches="tight", pad_inches=0.08)
    plt.close(ax.figure)
    return paths


def new_axes():
    fig, ax = plt.subplots(figsize=(6.0, 4.6))
    ax.set_xscale("log")
    ax.set_yscale("log")
    return ax


def fig1(p, fits, summary, out):
    ax = new_axes()
    x, xerr = p["P_norm"], p["P_norm_stderr"]
    xs_r = scatter_signed(ax, summary, "fig1", "rho/rho0 - 1", x, xerr, p["rho_dev"], p["rho_dev_stderr"],
                          "tab:blue", "s", "s", L_RHO + r" $> 0$", L_RHO + r" $< 0$ (abs.)")
    xs_d = scatter_signed(ax, summary, "fig1", "S_diss/Sigma_shear - 1", x, xerr, p["diss_dev"],
                          p["diss_dev_stderr"], "tab:red", "o", "^", L_DISS + r" $> 0$",
                          L_DISS + r" $< 0$ (abs.)")
    seed_dots(ax, p, "P_norm", "diss_dev")
    xs = np.concatenate([xs_r, xs_d])
    grid = curve_x(xs)
    fit = fits.get("eq16")
    par = fit_params(fits, "eq16", ["k"], summary, "fig1")
    if par is not None and grid is not None and par[0] != 0:
        (k,) = par
        ax.plot(grid, grid / k, "-", color="tab:blue", lw=1.2, zorder=2,
                label=rf"Eq. 16: $\rho/\rho_0 - 1 = (P_\mathrm{{tot}}/\Sigma_\mathrm{{stiff}})/k$"
                      f"\n{pm(fit, 'k')}, {gof(fit)}")
    ax.axhline(0.005, color="0.4", ls=(0, (1, 2)), lw=0.9, zorder=1,
               label=r"$|S_\mathrm{diss}/\Sigma_\mathrm{shear} - 1| = 0.005$ (the 0.5 % band)")
    thr = fits.get("threshold")
    if thr is not None:
        v = thr.get("value")
        if isinstance(v, (int, float)) and math.isfinite(v) and v > 0:
            ax.axvline(v, color="k", ls=":", lw=1.2, zorder=1,
                       label=r"threshold of the 0.5 % band: $P_\mathrm{tot}/\Sigma_\mathrm{stiff}$ = "
                             f"{fnum(v)}\n(bracketed by the classes at {fnum(thr.get('lower'))} and "
                             f"{fnum(thr.get('upper'))})")
        else:
            summary.note(f"fig1: threshold not drawn (value {fnum(v)}, status {thr.get('status', '?')}, "
                         f"bracket {fnum(thr.get('lower'))} .. {fnum(thr.get('upper'))})")
    ax.set_xlabel(L_P)
    ax.set_ylabel(r"$|\rho/\rho_0 - 1|$,  $|S_\mathrm{diss}/\Sigma_\mathrm{shear} - 1|$")
    return finish(ax, out)


def fig2(p, fits, summary, out):
    ax = new_axes()
    xs = scatter_signed(ax, summary, "fig2", "S_kin/Sigma_shear", p["Re_over_I"], p["Re_over_I_stderr"],
                        p["kin"], p["kin_stderr"], "tab:green", "o", "^", r"$S_\mathrm{kin} > 0$",
                        r"$S_\mathrm{kin} < 0$ (abs.)")
    seed_dots(ax, p, "Re_over_I", "kin")
    fit = fits.get("eq17")
    par = fit_params(fits, "eq17", ["a", "b"], summary, "fig2")
    grid = curve_x(xs)
    if par is not None and grid is not None:
        ax.plot(grid, par[0] * grid ** par[1], "-", color="k", lw=1.2, zorder=2,
                label=rf"Eq. 17: $a\,(\mathrm{{Re}}/I)^b$" f"\n{pm(fit, 'a')}, {pm(fit, 'b')}\n{gof(fit)}")
    ax.set_xlabel(L_REI)
    ax.set_ylabel(L_KIN)
    return finish(ax, out)


def fig3(p, fits, summary, out):
    ax = new_axes()
    xs = scatter_signed(ax, summary, "fig3", "S_pot/P_tot", p["J"], p["J_stderr"], p["pot_ratio"],
                        p["pot_ratio_stderr"], "tab:purple", "o", "^", r"$S_\mathrm{pot}/P_\mathrm{tot} > 0$",
                        r"$S_\mathrm{pot}/P_\mathrm{tot} < 0$ (abs.)")
    seed_dots(ax, p, "J", "pot_ratio")
    fit = fits.get("eq18")
    par = fit_params(fits, "eq18", ["mu_s", "I0"], summary, "fig3")
    grid = curve_x(xs)
    if par is not None and grid is not None:
        mu, i0 = par
        ax.plot(grid, mu + (1 - mu) / (i0 / grid + 1), "-", color="k", lw=1.2, zorder=2,
                label=r"Eq. 18: $\mu_s + (1 - \mu_s)/(I_0/J + 1)$"
                      f"\n{pm(fit, 'mu_s')}, {pm(fit, 'I0')}\n{gof(fit)}")
    ax.set_xlabel(L_J)
    ax.set_ylabel(L_POT)
    return finish(ax, out)


def fig4(p, fits, summary, out):
    ax = new_axes()
    xs = scatter_signed(ax, summary, "fig4", "P_tot/Sigma_stiff", p["x19"], None, p["P_norm"],
                        p["P_norm_stderr"], "tab:orange", "o", "^", r"$P_\mathrm{tot} > 0$",
                        r"$P_\mathrm{tot} < 0$ (abs.)")
    seed_dots(ax, p, "x19", "P_norm")
    fit = fits.get("eq19")
    par = fit_params(fits, "eq19", ["beta_inert", "beta_int", "m_int"], summary, "fig4")
    if par is not None and xs.size:
        bi, bn, m = par
        xc = fit.get("x_c")
        xc_ok = isinstance(xc, (int, float)) and math.isfinite(xc) and xc > 0
        # Show x_c on the axis when it lies within a decade of the data; otherwise only in the legend.
        lo, hi = float(np.min(xs)), float(np.max(xs))
        extra = [xc] if xc_ok and lo / 10 <= xc <= hi * 10 else []
        grid = curve_x(xs, extra)

        def eq19(x):
            return 1.0 / (1.0 / (bi * x ** 2) + 1.0 / (bn * x ** m))

        ax.plot(grid, eq19(grid), "-", color="k", lw=1.2, zorder=2,
                label=r"Eq. 19: $((\beta_\mathrm{inert} x^2)^{-1} + (\beta_\mathrm{int} x^{m_\mathrm{int}})^{-1})^{-1}$,"
                      r" $x = \mathrm{Ma}/\mathrm{Re}^{1/2}$"
                      f"\n{pm(fit, 'beta_inert')}, {pm(fit, 'beta_int')}\n{pm(fit, 'm_int')}, {gof(fit)}")
        ax.plot(grid, bi * grid ** 2, "--", color="0.55", lw=0.8, zorder=1,
                label=r"its branches $\beta_\mathrm{inert} x^2$ and $\beta_\mathrm{int} x^{m_\mathrm{int}}$")
        ax.plot(grid, bn * grid ** m, "--", color="0.55", lw=0.8, zorder=1)
        if xc_ok:
            if extra:
                ax.axvline(xc, color="k", ls=":", lw=1.0, zorder=1)
                ax.plot([xc], [eq19(xc)], "*", ms=12, color="tab:red", mec="k", zorder=4,
                        label=f"crossover of the branches: {pm(fit, 'x_c')}")
            else:
                summary.note(f"fig4: crossover x_c = {fnum(xc)} lies more than a decade outside the data "
                             f"({fnum(lo)} .. {fnum(hi)}): named in the legend only")
                ax.plot([], [], " ", label=f"crossover of the branches {pm(fit, 'x_c')} (off scale)")
        # Keep the axes on the data and the curve, not on the asymptotes far outside.
        ys = np.abs(p["P_norm"][np.isfinite(p["x19"]) & (p["x19"] > 0) & np.isfinite(p["P_norm"])])
        ys = np.concatenate([ys[ys > 0], eq19(grid)])
        ys = ys[np.isfinite(ys) & (ys > 0)]
        if ys.size:
            ax.set_ylim(np.min(ys) / 2, np.max(ys) * 2)
    ax.set_xlabel(L_X19)
    ax.set_ylabel(L_P)
    return finish(ax, out)


def main(argv):
    ap = argparse.ArgumentParser(description="Draw the paper's Figures 1-4 from an analysis file (PNG, PDF, SVG).")
    ap.add_argument("analysis", help="analysis file written by `sphshear analyze` (.h5)")
    ap.add_argument("--out", default=".", help="directory for fig1.png ... fig4.svg (created if needed)")
    ap.add_argument("--formats", default="png,pdf,svg", help="comma-separated: png, pdf, svg (default all three)")
    ap.add_argument("--dpi", type=int, default=200, help="resolution of the PNG (default 200)")
    args = ap.parse_args(argv)
    formats = [f.strip().lower() for f in args.formats.split(",") if f.strip()]
    if not formats or any(f not in ("png", "pdf", "svg") for f in formats):
        ap.error(f"--formats takes png, pdf, svg (got '{args.formats}')")

    points, fits, attrs, n = read_analysis(args.analysis)
    os.makedirs(args.out, exist_ok=True)
    summary = Summary()
    written = []
    for name, draw in (("fig1", fig1), ("fig2", fig2), ("fig3", fig3), ("fig4", fig4)):
        written += draw(points, fits, summary, (os.path.join(args.out, name), formats, args.dpi))
    print(f"{args.analysis}: {n} points (classes), fits: {', '.join(sorted(fits)) or 'none'}"
          f"{'; source ' + str(attrs['source']) if 'source' in attrs else ''}")
    missing = [g for g in ("eq16", "eq17", "eq18", "eq19", "threshold") if g not in fits]
    if missing:
        summary.note(f"missing /fits groups (nothing drawn for them): {', '.join(missing)}")
    summary.print()
    print("wrote " + " ".join(written))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
