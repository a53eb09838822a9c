#!/usr/bin/env python3
"""Plot one run file: the stresses, the pressure and the density against strain.

    python3 scripts/plot_run.py RUN.h5 [-o OUTPREFIX] [--formats pdf,png] [--dpi 200]

Writes OUTPREFIX.pdf and OUTPREFIX.png (OUTPREFIX defaults to RUN without its .h5, next to the file; with
--formats any of pdf, svg, png, comma-separated) and prints what it wrote and a summary of the run.

Six panels share the strain axis: S_kin, S_pot, S_diss and S_tot over Sigma_shear (Cauchy sign,
S = -sigma_xz, docs/hdf5-schema.md), P_tot = tr(sigma^tot)/3 over Sigma_stiff and the mean summation density
over rho0, one point per stress sample (runs of more than 4000 samples are drawn as means of consecutive
samples, and the legend says how many). A pre-shear (shear.pre_strain) is marked by a dotted line at its end.

For a complete run the averaging window of /results (strain averaging_start_strain .. pre_strain +
total_strain) is shaded, its mean is drawn as a line with its standard error band, and each half of the
window as a line of its own mean: the drift that /results records for the quantity (NAME_drift, the change
between the halves in combined standard errors, docs/physics.md §8) is in the legend, in red above 4 (the
limit above which the run is not stationary). A file of a run that is still running (or stopped, or
failed) has no /results: nothing is shaded, and the legend and the printed summary say so. A file that is
not a sphshear run file is refused with one line on stderr and exit status 2.

A run file that a running sphshear holds open cannot be read; HDF5_USE_FILE_LOCKING=FALSE in the
environment gives a preview of it as of its last flush (docs/hdf5-schema.md, "Files of a running run").
Runs under /usr/bin/python3 with Debian's numpy, h5py and matplotlib.
"""
import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sphshear_io  # noqa: E402  (scripts/sphshear_io.py)

MAX_POINTS = 4000   # above this many samples, draw means of consecutive samples
DRIFT_LIMIT = 4.0   # kDriftLimit (src/io/run_record.hpp, docs/physics.md §8)

# (series key, /results name, label of the normalised quantity, label in Pa when the scale is 0, scale)
PANELS = [
    ("S_kin", "S_kin", r"$S_\mathrm{kin}/\Sigma_\mathrm{shear}$", r"$S_\mathrm{kin}$ [Pa]", "shear"),
    ("S_pot", "S_pot", r"$S_\mathrm{pot}/\Sigma_\mathrm{shear}$", r"$S_\mathrm{pot}$ [Pa]", "shear"),
    ("S_diss", "S_diss", r"$S_\mathrm{diss}/\Sigma_\mathrm{shear}$", r"$S_\mathrm{diss}$ [Pa]", "shear"),
    ("S_tot", "S_tot", r"$S_\mathrm{tot}/\Sigma_\mathrm{shear}$", r"$S_\mathrm{tot}$ [Pa]", "shear"),
    ("P_tot", "P_tot", r"$P_\mathrm{tot}/\Sigma_\mathrm{stiff}$", r"$P_\mathrm{tot}$ [Pa]", "stiff"),
    ("rho", "density_mean", r"$\langle\rho_i\rangle/\rho_0$", r"$\langle\rho_i\rangle$ [kg/m$^3$]", "rho0"),
]


class Refused(Exception):
    """The input cannot be plotted; the message is one line."""


def fnum(v, digits=4):
    return f"{v:.{digits}g}" if sphshear_io.finite(v) else "n/a"


def read(path):
    """The series, scales, window and results of a run file, as plain values."""
    try:
        run = sphshear_io.RunFile(path)
    except sphshear_io.SchemaError as e:
        raise Refused(str(e))
    except FileNotFoundError as e:
        raise Refused(str(e))
    except OSError as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        hint = (" (a running sphshear holds it; HDF5_USE_FILE_LOCKING=FALSE reads a preview)"
                if "lock" in msg.lower() else "")
        raise Refused(f"{path}: cannot be opened: {msg}{hint}")
    with run:
        try:
            raw = run.stress_series(normalised=False)
        except KeyError as e:
            raise Refused(f"{path}: /timeseries lacks {e}")
        d, p = run.dimensionless, run.parameters
        scales = {"shear": float(d.get("Sigma_shear", math.nan)), "stiff": float(d.get("Sigma_stiff", math.nan)),
                  "rho0": float(p.get("rho0", math.nan))}
        return dict(series=raw, scales=scales, status=run.status, results=run.results,
                    window=run.averaging_window(), pre=run.pre_strain, total=run.total_strain,
                    Re=d.get("Re"), Ma=d.get("Ma"), N=p.get("n_particles"), units=run.units("timeseries"))


def halves(strain, y, lo):
    """Means of the two halves (by samples, as the run splits its window) of the samples in the window that
    starts at strain lo: ((x0, x1, mean), (x0, x1, mean)), or None with fewer than 2 samples."""
    sel = strain >= lo * (1 - 1e-12) if lo > 0 else strain >= lo
    xs, ys = strain[sel], y[sel]
    n = len(ys)
    if n < 2:
        return None
    m = n // 2
    return ((xs[0], xs[m - 1], float(np.mean(ys[:m]))), (xs[m], xs[-1], float(np.mean(ys[m:]))))


def decimate(x, y):
    """At most MAX_POINTS points: means of k consecutive samples. Returns (x, y, k)."""
    n = len(x)
    if n <= MAX_POINTS:
        return x, y, 1
    k = int(math.ceil(n / MAX_POINTS))
    m = n // k
    return (x[:m * k].reshape(m, k).mean(axis=1), y[:m * k].reshape(m, k).mean(axis=1), k)


def plot(data, name, stem, formats, dpi):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = data["series"]
    strain = s["strain"]
    res = data["results"]
    lo, hi = data["window"]
    averaged = res is not None
    fig, axes = plt.subplots(len(PANELS), 1, sharex=True, figsize=(10.0, 10.0), constrained_layout=True)
    lines = []
    for ax, (key, rname, label, label_pa, scale_name) in zip(axes, PANELS):
        if key not in s:
            ax.text(0.5, 0.5, "not in this file", transform=ax.transAxes, ha="center", va="center")
            ax.set_ylabel(label)
            continue
        scale = data["scales"][scale_name]
        norm = sphshear_io.finite(scale) and scale != 0
        y = s[key] / scale if norm else s[key]
        x_d, y_d, k = decimate(strain, y)
        ax.plot(x_d, y_d, "-", lw=0.6, color="tab:blue",
                label="samples" if k == 1 else f"means of {k} samples", zorder=2)
        ax.set_ylabel(label if norm else label_pa)
        if data["pre"] > 0:
            ax.axvline(data["pre"], color="0.3", ls=":", lw=0.9, zorder=1,
                       label="end of pre-shear" if ax is axes[0] else None)
        if key == "S_diss" and norm:
            ax.axhline(1.0, color="0.5", ls="--", lw=0.8, zorder=1,
                       label=r"ideal viscous: $S_\mathrm{diss} = \Sigma_\mathrm{shear}$")
        summary = f"{key}: "
        if averaged:
            ax.axvspan(lo, hi, color="0.85", lw=0, zorder=0,
                       label=f"averaging window, strain {lo:g}..{hi:g}" if ax is axes[0] else None)
            f = scale if norm else 1.0
            mean, err = res.get(rname, math.nan), res.get(rname + "_stderr", math.nan)
            if sphshear_io.finite(mean):
                mean /= f
                err = err / f if sphshear_io.finite(err) else math.nan
                ax.hlines(mean, lo, hi, color="k", lw=1.2, zorder=4,
                          label=f"mean {fnum(mean)} ± {fnum(err, 2)} (/results)")
                if sphshear_io.finite(err):
                    ax.fill_between([lo, hi], mean - err, mean + err, color="k", alpha=0.15, lw=0, zorder=3)
            drift = res.get(rname + "_drift", math.nan)
            h = halves(strain, y, lo)
            if h is not None:
                bad = sphshear_io.finite(drift) and abs(drift) > DRIFT_LIMIT
                colour = "tab:red" if bad else "tab:orange"
                dtext = (f"drift {fnum(drift, 2)} s.e." + (", |drift| > 4: not stationary" if bad else "")
                         if sphshear_io.finite(drift) else "drift not recorded")
                for i, (x0, x1, m) in enumerate(h):
                    ax.hlines(m, x0, x1, color=colour, lw=1.6, ls="--", zorder=5,
                              label=f"halves {fnum(h[0][2])} → {fnum(h[1][2])}, {dtext}" if i == 0 else None)
            summary += f"mean {fnum(mean)} ± {fnum(err, 2)}, drift {fnum(drift, 2)}"
        else:
            summary += f"last sample {fnum(float(y[-1]))}" if len(y) else "no samples"
        lines.append(summary)
        ax.grid(True, lw=0.3, alpha=0.5)
    if not averaged:
        axes[0].plot([], [], " ", label=f"status '{data['status']}':\nno /results, no averaging window shaded")
    for ax in axes:
        # Beside the panel, so that it never hides a sample.
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False, borderaxespad=0)
    axes[-1].set_xlabel(r"strain $\dot\gamma t$")
    head = (f"{name}: Re = {fnum(data['Re'], 3)}, Ma = {fnum(data['Ma'], 3)}, "
            f"N = {data['N']}, status {data['status']}")
    if averaged and sphshear_io.finite(res.get("max_abs_drift", math.nan)):
        md = res["max_abs_drift"]
        head += (f"; largest drift {fnum(md, 2)} ({res.get('max_drift_quantity', '?')}): "
                 + ("not stationary" if md > DRIFT_LIMIT else "stationary"))
    fig.text(0.01, 1.0, head, fontsize=8, va="bottom", ha="left")
    paths = sphshear_io.write_figure(fig, stem, formats, dpi, bbox_inches="tight", pad_inches=0.05)
    plt.close(fig)
    return paths, lines, head


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="See the top of scripts/plot_run.py for what is drawn.")
    ap.add_argument("run", help="run file of `sphshear run` (.h5)")
    ap.add_argument("-o", "--out", default="", help="output prefix (default: RUN without .h5)")
    ap.add_argument("--formats", default="pdf,png", help="comma-separated: pdf, svg, png (default pdf,png)")
    ap.add_argument("--dpi", type=int, default=200, help="resolution of raster formats (default 200)")
    args = ap.parse_args(argv)
    formats = [f.strip().lower() for f in args.formats.split(",") if f.strip()]
    unknown = [f for f in formats if f not in ("pdf", "svg", "png")]
    if not formats or unknown:
        print(f"plot_run: error: --formats takes pdf, svg, png (got '{args.formats}')", file=sys.stderr)
        return 2
    stem = args.out or (args.run[:-3] if args.run.endswith(".h5") else args.run)
    try:
        data = read(args.run)
        if len(data["series"]["strain"]) == 0:
            raise Refused(f"{args.run}: no stress samples in /timeseries yet")
        paths, lines, head = plot(data, os.path.basename(args.run), stem, formats, args.dpi)
    except Refused as e:
        print(f"plot_run: error: {e}", file=sys.stderr)
        return 2
    print(head)
    if data["results"] is None:
        print(f"no /results (status '{data['status']}'): nothing averaged, no window shaded")
    else:
        lo, hi = data["window"]
        print(f"averaging window: strain {lo:g}..{hi:g} ({data['results'].get('n_samples_averaged', '?')} samples)")
    for line in lines:
        print("  " + line)
    print("wrote " + " ".join(paths))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
