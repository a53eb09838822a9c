#!/usr/bin/env python3
"""Plot the structure of one run: which arrangement its particles are in, along the run.

    python3 scripts/plot_structure.py RUN.h5 [--out STEM] [--formats png,pdf,svg] [--dpi 200]

Writes STEM.png, STEM.pdf and STEM.svg (default STEM: RUN-structure next to the run file; an --out that ends
in .png, .pdf or .svg has that ending dropped) and prints their paths. Left: the layer order psi of planes
of constant x and the global bond order Q6 against strain, with the averaging window shaded and the layered
threshold psi = 0.5 dashed; the legend gives the arrangement over the window from /results. Right: g(r) at
the packed start, at the start of the averaging window and at the end. Reads /structure
(docs/hdf5-schema.md; a run file without it gets one from `sphshear structure RUN.h5 --write`). Runs under
/usr/bin/python3 with Debian's numpy, h5py, matplotlib.
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sphshear_io  # noqa: E402  (scripts/sphshear_io.py)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run")
    p.add_argument("--out", default="", help="output stem (default: RUN-structure)")
    p.add_argument("--formats", default="png,pdf,svg", help="comma-separated: png, pdf, svg (default all three)")
    p.add_argument("--dpi", type=int, default=200, help="resolution of the PNG (default 200)")
    args = p.parse_args()
    formats = [x.strip().lower() for x in args.formats.split(",") if x.strip()]
    if not formats or any(x not in ("png", "pdf", "svg") for x in formats):
        p.error(f"--formats takes png, pdf, svg (got '{args.formats}')")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    try:
        f = sphshear_io.RunFile(args.run)
    except (sphshear_io.SchemaError, OSError) as e:
        sys.exit(f"plot_structure: {e}")
    with f:
        st = f.structure()
        if st is None:
            sys.exit(f"plot_structure: {args.run} has no /structure; add one with "
                     f"`sphshear structure {args.run} --write`")
        strain, layer, q6 = st["strain"], st["layer_order"], st["Q6_global"]
        g_r, r_max = st["g_r"], float(st["r_max"])
        s = float(f.parameters["s"])
        pre, total = f.pre_strain, f.total_strain
        arrangement = ""
        if f.results is not None and "arrangement" in f.results:
            arrangement = str(f.results["arrangement"])
    start = pre + 0.5 * total
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.5, 3.6))
    a.axvspan(start, pre + total, color="grey", alpha=0.15, lw=0,
              label=f"averaging window, strain {start:g}..{pre + total:g}")
    a.plot(strain, layer, marker=".", label=r"layer order $\psi$")
    a.plot(strain, q6, marker=".", label=r"global bond order $Q_6$")
    a.axhline(0.5, color="grey", ls="--", lw=0.8, label=r"layered above $\psi = 0.5$")
    if arrangement:
        a.plot([], [], " ", label=f"arrangement over the window: {arrangement}")
    a.set_xlabel(r"strain $\dot\gamma t$")
    a.set_ylabel(r"order parameter $\psi$, $Q_6$")
    a.set_ylim(0, 1.05)
    a.legend(fontsize=7.5)
    bins = g_r.shape[1]
    r = (np.arange(bins) + 0.5) * r_max / bins / s
    k_win = int(np.searchsorted(strain, start * (1 - 1e-12)))
    k_mid = min(k_win, len(strain) - 1)
    for k, label in [(0, f"packed start, strain {strain[0]:.3g}"),
                     (k_mid, f"start of the window, strain {strain[k_mid]:.3g}"),
                     (len(strain) - 1, f"end, strain {strain[-1]:.3g}")]:
        b.plot(r, g_r[k], lw=1, label=label)
    b.set_xlabel(r"pair distance $r/s$")
    b.set_ylabel(r"pair correlation $g(r)$")
    b.legend(fontsize=7.5)
    fig.tight_layout()
    stem = args.out or os.path.splitext(args.run)[0] + "-structure"
    if os.path.splitext(stem)[1].lower() in (".png", ".pdf", ".svg"):
        stem = os.path.splitext(stem)[0]
    for path in sphshear_io.write_figure(fig, stem, formats, args.dpi):
        print(path)


if __name__ == "__main__":
    main()
