#!/usr/bin/env python3
"""Write a synthetic analysis file (the layout of `sphshear analyze`) for trying scripts/plot_figures.py.

    python3 scripts/make_test_analysis.py OUT.h5 [--n 40] [--seed 1] [--noise 0.03] [--n-bad 2] [--no-fits]

The points follow the paper's laws (Bierwisch & Polfer, Eqs. 16-19) with the parameters below, with
Gaussian noise of the stated standard errors, some negative values (S_kin and S_diss/Sigma_shear - 1 near
0), and `--n-bad` classes with a negative total pressure (I, Re/I and J are then NaN, as in a real run).
The fit attributes are the generating parameters, with chi2 and p-value of the data against them.

    x = Ma/Re^(1/2) log-uniform in [--x-min, --x-max], Re log-uniform in [1e-6, 1e-1], Ma = x Re^(1/2)
    Eq. 19  P_tot/Sigma_stiff = ((beta_inert x^2)^-1 + (beta_int x^m_int)^-1)^-1
    Eq. 16  rho/rho0 - 1 = (P_tot/Sigma_stiff) / k
    (Ma/I)^2 = J = P_tot/Sigma_stiff, so I = Ma / J^(1/2) and Re/I = Re J^(1/2) / Ma
    Eq. 17  S_kin/Sigma_shear = a (Re/I)^b
    Eq. 18  S_pot/P_tot = mu_s + (1 - mu_s)/(I0/J + 1)
    S_diss/Sigma_shear - 1 = -0.005 J / threshold (+ noise 0.0015): within 0.5 % below the threshold

Runs under /usr/bin/python3 with Debian's numpy and h5py.
"""
import argparse
import math
import sys

import h5py
import numpy as np


def gamma_q(a, x):
    """Regularised upper incomplete gamma function Q(a, x) (Numerical Recipes: series / continued fraction)."""
    if not (a > 0 and x >= 0) or math.isnan(x):
        return float("nan")
    if x == 0:
        return 1.0
    gln = math.lgamma(a)
    if x < a + 1:
        ap, s, d = a, 1.0 / a, 1.0 / a
        for _ in range(10000):
            ap += 1
            d *= x / ap
            s += d
            if abs(d) < abs(s) * 1e-15:
                break
        return max(0.0, 1.0 - s * math.exp(-x + a * math.log(x) - gln))
    b = x + 1 - a
    c = 1.0 / 1e-300
    d = 1.0 / b
    h = d
    for i in range(1, 10000):
        an = -i * (i - a)
        b += 2
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1.0 / d
        de = d * c
        h *= de
        if abs(de - 1) < 1e-15:
            break
    return math.exp(-x + a * math.log(x) - gln) * h


def goodness(y, sy, model, n_par):
    ok = np.isfinite(y) & np.isfinite(sy) & (sy > 0) & np.isfinite(model)
    chi2 = float(np.sum(((y[ok] - model[ok]) / sy[ok]) ** 2))
    n = int(ok.sum())
    dof = n - n_par
    red = chi2 / dof if dof > 0 else float("nan")
    p = gamma_q(dof / 2.0, chi2 / 2.0) if dof > 0 else float("nan")
    return dict(chi2=chi2, dof=np.int64(dof), reduced_chi2=red, p_value=p, n_points=np.int64(n),
                converged=np.int64(1))


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", help="analysis file to write (.h5)")
    ap.add_argument("--n", type=int, default=40, help="number of classes (points), default 40")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--noise", type=float, default=0.03, help="relative standard error of P, rho, S_pot/P (0.03)")
    ap.add_argument("--n-bad", type=int, default=2, help="classes with P_tot < 0 (NaN I), default 2")
    ap.add_argument("--x-min", type=float, default=1e-4)
    ap.add_argument("--x-max", type=float, default=1e-1)
    ap.add_argument("--k", type=float, default=1.0)
    ap.add_argument("--a", type=float, default=1e-3)
    ap.add_argument("--b", type=float, default=2.0)
    ap.add_argument("--mu-s", type=float, default=0.1)
    ap.add_argument("--I0", type=float, default=1e-2)
    ap.add_argument("--beta-inert", type=float, default=1.0)
    ap.add_argument("--beta-int", type=float, default=0.3)
    ap.add_argument("--m-int", type=float, default=2.0 / 3.0)
    ap.add_argument("--threshold", type=float, default=1e-3, help="P_tot/Sigma_stiff where |S_diss/Sigma_shear - 1| = 0.5 %%")
    ap.add_argument("--no-fits", action="store_true", help="write /points only (no /fits groups)")
    args = ap.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    n = args.n
    x19 = np.exp(rng.uniform(np.log(args.x_min), np.log(args.x_max), n))
    re = np.exp(rng.uniform(np.log(1e-6), np.log(1e-1), n))
    ma = x19 * np.sqrt(re)

    def eq19(x):
        return 1.0 / (1.0 / (args.beta_inert * x ** 2) + 1.0 / (args.beta_int * x ** args.m_int))

    def eq18(j):
        return args.mu_s + (1.0 - args.mu_s) / (args.I0 / j + 1.0)

    rel = args.noise
    p_true = eq19(x19)
    p_err = rel * p_true
    p = p_true + rng.normal(0, 1, n) * p_err
    rho_true = p / args.k
    rho_err = rel * np.abs(rho_true)
    rho = rho_true + rng.normal(0, 1, n) * rho_err

    # Classes with a negative total pressure: P and rho negative, I (and Re/I, J) NaN.
    bad = rng.choice(n, size=min(max(args.n_bad, 0), n), replace=False)
    p[bad] = -np.abs(p[bad])
    rho[bad] = -np.abs(rho[bad])

    with np.errstate(invalid="ignore", divide="ignore"):
        inertial = np.where(p > 0, ma / np.sqrt(p), np.nan)  # I = Ma / (P_tot/Sigma_stiff)^(1/2)
        inertial_err = 0.5 * inertial * p_err / np.abs(p)
        j = (ma / inertial) ** 2
        j_err = 2 * j * inertial_err / inertial
        re_i = re / inertial
        re_i_err = re_i * inertial_err / inertial

    kin_true = args.a * np.where(np.isfinite(re_i), re_i, 1.0) ** args.b
    kin_err = 0.1 * kin_true
    kin = kin_true + rng.normal(0, 1, n) * kin_err
    flip = rng.random(n) < 0.2  # S_kin of either sign, as at low Re/I in the paper
    kin[flip] = -kin[flip]

    diss_err = np.full(n, 0.0015)
    j_for_diss = np.where(np.isfinite(j), j, np.abs(p))
    diss_true = -0.005 * j_for_diss / args.threshold
    diss = diss_true + rng.normal(0, 1, n) * diss_err

    pot_true = eq18(np.where(np.isfinite(j), j, np.abs(p)))
    pot_err = rel * pot_true
    pot = pot_true + rng.normal(0, 1, n) * pot_err
    pot[bad] = -pot[bad]  # S_pot / P_tot with P_tot < 0

    order = np.argsort(x19)
    cols = dict(Re=re, Ma=ma, rho_dev=rho, rho_dev_stderr=rho_err, P_norm=p, P_norm_stderr=p_err,
                diss_dev=diss, diss_dev_stderr=diss_err, kin=kin, kin_stderr=kin_err, Re_over_I=re_i,
                Re_over_I_stderr=re_i_err, pot_ratio=pot, pot_ratio_stderr=pot_err, J=j, J_stderr=j_err, x19=x19)

    with h5py.File(args.out, "w") as f:
        f.attrs["schema"] = "sphshear-analysis/1"
        f.attrs["source"] = f"synthetic: scripts/make_test_analysis.py --seed {args.seed} --n {n}"
        g = f.create_group("points")
        for name, v in cols.items():
            g.create_dataset(name, data=np.asarray(v, dtype=np.float64)[order])
        g.create_dataset("class_id", data=np.arange(n, dtype=np.int64))
        if args.no_fits:
            return 0
        fits = f.create_group("fits")
        good = p > 0

        def put(name, params, y, sy, model, n_par):
            grp = fits.create_group(name)
            for k, v in params.items():
                grp.attrs[k] = float(v)
                grp.attrs[k + "_stderr"] = abs(float(v)) * 0.02
            for k, v in goodness(y, sy, model, n_par).items():
                grp.attrs[k] = v

        put("eq16", dict(k=args.k), p, p_err, args.k * rho, 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            ly, lsy = np.log(np.abs(kin)), kin_err / np.abs(kin)
            put("eq17", dict(a=args.a, b=args.b), ly, lsy, np.log(args.a) + args.b * np.log(re_i), 2)
            put("eq18", dict(mu_s=args.mu_s, I0=args.I0), np.where(good, pot, np.nan), pot_err, eq18(j), 2)
            x_c = (args.beta_int / args.beta_inert) ** (1.0 / (2.0 - args.m_int))
            put("eq19", dict(beta_inert=args.beta_inert, beta_int=args.beta_int, m_int=args.m_int, x_c=x_c),
                np.where(good, np.log(np.abs(p)), np.nan), p_err / np.abs(p), np.log(eq19(x19)), 3)
        # The S_diss threshold: the generating value, bracketed by the data points around it.
        t = fits.create_group("threshold")
        pos = np.sort(p[good])
        below, above = pos[pos <= args.threshold], pos[pos > args.threshold]
        t.attrs["value"] = float(args.threshold)
        t.attrs["lower"] = float(below[-1]) if below.size else 0.0
        t.attrs["upper"] = float(above[0]) if above.size else float("inf")
        t.attrs["status"] = "bracketed"
        for k, v in goodness(diss, diss_err, diss_true, 0).items():
            t.attrs[k] = v
        t.attrs["n_points"] = np.int64(good.sum())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
