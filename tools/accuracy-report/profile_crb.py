#!/usr/bin/python3
"""Cramer-Rao bound on the silhouette size of a shaded sphere (README "Accuracy").

The profile refinement (src/measure/profile_refine.cpp) fits, over every pixel
within `reach` of the silhouette, the pooled radial profile
    I(d) = bg + A Phi(x) + B sqrt(sigma) g(x),   x = (shift - d) / sigma,
    g(x) = integral_0^inf sqrt(t) phi(x - t) dt,
with all five parameters free. This prints the smallest standard deviation any
unbiased estimator of `shift` (the size) can reach for the accuracy-report's
Lambert scene (contrast 180, 35 % left at the limb, blur 1 px + the pixel's
area, Gaussian noise 2 grey levels), and the range error it means, so the
figures the tool measures can be put beside what the pixels hold.

    /usr/bin/python3 tools/accuracy-report/profile_crb.py
"""
import numpy as np
from math import erf, pi, sqrt

CONTRAST, AMBIENT, NOISE, SIGMA, FX, RADIUS_MM = 180.0, 0.35, 2.0, 1.04, 2303.0, 14.0

_t = np.linspace(0.0, 60.0, 6001)
_dt = _t[1] - _t[0]


def g(x):
    return np.array([np.sum(np.sqrt(_t) * np.exp(-0.5 * (v - _t) ** 2)) * _dt / sqrt(2 * pi) for v in x])


def model(theta, d):
    shift, sig, bg, a, b = theta
    x = (shift - d) / sig
    return bg + a * 0.5 * (1 + np.vectorize(erf)(x / sqrt(2))) + b * np.sqrt(sig) * g(x)


def crb_shift(rho, reach, fixed=()):
    theta = np.array([0.0, SIGMA, 20.0, AMBIENT * CONTRAST, (1 - AMBIENT) * CONTRAST * sqrt(2 / rho)])
    d = np.arange(-reach, reach, 0.1) + 0.05
    pixels = 2 * pi * rho * 0.1  # per 0.1 px of distance, all round the circumference
    jac = np.zeros((d.size, 5))
    for k in range(5):
        h = 1e-5 * max(1.0, abs(theta[k]))
        up, dn = theta.copy(), theta.copy()
        up[k] += h
        dn[k] -= h
        jac[:, k] = (model(up, d) - model(dn, d)) / (2 * h)
    fisher = pixels * jac.T @ jac / NOISE**2
    free = [k for k in range(5) if k not in fixed]
    return sqrt(np.linalg.inv(fisher[np.ix_(free, free)])[0, 0])


def main():
    print("| Z (mm) | image radius (px) | reach (px) | CRB sd(size), all free (px) | range sd (mm) | "
          "CRB with the photometry (A, B) known (px) |")
    print("|---|---|---|---|---|---|")
    for z in (250.0, 400.0, 600.0):
        rho = FX * RADIUS_MM / z
        reach = min(0.2 * rho, 20.0)
        sd = crb_shift(rho, reach)
        print(f"| {z:.0f} | {rho:.0f} | {reach:.1f} | {sd:.4f} | {z * sd / rho:.4f} | "
              f"{crb_shift(rho, reach, fixed=(3, 4)):.4f} |")


if __name__ == "__main__":
    main()
