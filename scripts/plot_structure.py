#!/usr/bin/env python3
"""Plot the structure of one run: which arrangement its particles are in, along the run.

    python3 scripts/plot_structure.py RUN.h5 [--out FILE.png]

Left: the layer order psi of planes of constant x and the global bond order Q6 against strain, with the
averaging window shaded and the layered threshold 0.5 dashed. Right: g(r) at the packed start, at the start of
the averaging window and at the end. Reads /structure (docs/hdf5-schema.md; a run file without it gets one
from `sphshear structure RUN.h5 --write`). Runs under /usr/bin/python3 with Debian's numpy, h5py, matplotlib.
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
    p.add_argument("--out", default="")
    args = p.parse_args()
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
    a.axvspan(start, pre + total, color="grey", alpha=0.15, lw=0, label="averaging window")
    a.plot(strain, layer, marker=".", label="layer order ψ")
    a.plot(strain, q6, marker=".", label="Q6 (global)")
    a.axhline(0.5, color="grey", ls="--", lw=0.8)
    a.set_xlabel("strain γ̇t")
    a.set_ylabel("order parameter")
    a.set_ylim(0, 1.05)
    a.legend(fontsize=8)
    bins = g_r.shape[1]
    r = (np.arange(bins) + 0.5) * r_max / bins / s
    k_win = int(np.searchsorted(strain, start * (1 - 1e-12)))
    for k, label in [(0, "packed start"), (min(k_win, len(strain) - 1), f"strain {strain[min(k_win, len(strain) - 1)]:.3g}"),
                     (len(strain) - 1, f"end, strain {strain[-1]:.3g}")]:
        b.plot(r, g_r[k], lw=1, label=label)
    b.set_xlabel("r / s")
    b.set_ylabel("g(r)")
    b.legend(fontsize=8)
    if arrangement:
        fig.text(0.01, 0.01, f"arrangement over the window: {arrangement}", fontsize=8)
    fig.tight_layout()
    out = args.out or os.path.splitext(args.run)[0] + "-structure.png"
    fig.savefig(out, dpi=130)
    print(out)


if __name__ == "__main__":
    main()
