"""Is the bump of bump3/bump4 resolvable at the cases' N? (docs/cases.md)

For each field: the error of a single-width RBF network on an LHS pattern (the background
alone and the whole field, spread = factor x the rule N^(-1/d)), the bump's own mean square
over the box, and an "oracle" two-scale fit: N - (2d + 1) LHS samples with wide Gaussians
plus 2d + 1 samples on the bump (centre and +-sigma along each axis) with Gaussians of
width sigma (x 0.5, 1, 1.5), output weights by least squares on all of them. Errors are mean
squares on an 8,192-point scrambled Sobol set.

    python bench/bench_bump_oracle.py
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import qmc

from tilt_model.plants import get_plant
from tilt_surrogate.rbf import RBFNetwork, spread_to_width


def gauss(X, C, s):
    return np.exp(-0.5 * ((X[:, None, :] - C[None]) ** 2).sum(-1) / s**2)


def main():
    for name, N in (("bump3", 60), ("bump4", 100)):
        p = get_plant(name)
        d = p.input_dim
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            Xv = qmc.Sobol(d, seed=7).random(8192)
        yv = p.evaluate(Xv)[:, 0]
        bv = p.background(Xv)
        unit = [[0.0, 1.0]] * d
        print(f"{name}: N = {N}, the bump's mean square over the box {(p.bump(Xv) ** 2).mean():.2e}")
        X = qmc.LatinHypercube(d=d, seed=1).random(N)
        for f in (0.5, 1, 2, 4, 8):
            s = f * N ** (-1 / d)
            e_bg = ((RBFNetwork(spread=s).fit(X, p.background(X), bounds=unit).predict(Xv)[:, 0] - bv) ** 2).mean()
            e = ((RBFNetwork(spread=s).fit(X, p.evaluate(X), bounds=unit).predict(Xv)[:, 0] - yv) ** 2).mean()
            print(f"  LHS, one width x{f:g}: background alone {e_bg:.2e}, whole field {e:.2e}")
        k = 1 + 2 * d
        c = np.asarray(p.center)
        Xb = np.array([c] + [c + sg * p.sigma * np.eye(d)[i] for i in range(d) for sg in (-1, 1)])
        Xl = qmc.LatinHypercube(d=d, seed=1).random(N - k)
        Xa = np.vstack([Xl, Xb])
        y = p.evaluate(Xa)[:, 0]
        for f in (1, 2, 4):
            sw = spread_to_width(f * N ** (-1 / d))
            for fn in (0.5, 1.0, 1.5):
                H = np.hstack([gauss(Xa, Xl, sw), gauss(Xa, Xb, fn * p.sigma), np.ones((len(Xa), 1))])
                w = np.linalg.lstsq(H, y, rcond=1e-10)[0]
                Hv = np.hstack([gauss(Xv, Xl, sw), gauss(Xv, Xb, fn * p.sigma), np.ones((len(Xv), 1))])
                print(f"  two-scale oracle: wide x{f:g}, narrow {fn:g} sigma: {((Hv @ w - yv) ** 2).mean():.2e}")


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
