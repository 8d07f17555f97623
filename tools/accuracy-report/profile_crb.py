#!/usr/bin/python3
"""Cramer-Rao bound on the silhouette size of a shaded sphere (docs/accuracy-and-speed.md).

The profile refinement (src/measure/profile_refine.cpp) fits, over every pixel
from `reach_in` inside to `reach_out` outside the silhouette, the pooled radial
profile
    I(d) = bg + A Phi(x) + B sqrt(sigma) g(x),   x = (shift - d) / sigma,
    g(x) = sum_k c_k (sigma / rho)^k integral_0^inf t^(k + 1/2) phi(x - t) dt,
    c = (1, -1/4, -1/32, -1/128)   (cos of the surface angle near the limb),
with all five parameters (shift, sigma, bg, A, B) free. This prints the
smallest standard deviation any unbiased estimator of `shift` (the size) can
reach for the accuracy-report's Lambert scene (contrast 180, 35 % left at the
limb, blur 1 px + the pixel's area, Gaussian noise 2 grey levels) with the
pipeline's reach rule, and the range error it means, so the figures the tool
measures can be put beside what the pixels hold.

    /usr/bin/python3 tools/accuracy-report/profile_crb.py

It then checks the bound accuracy-report's envelope table prints for flat and
backlit spheres (src/eval/crb.cpp: a 1D radial profile, nuisances free)
against the closed form of issue #11,
    sd(rho) ~ (s / C) sqrt(sigma_eff / (sqrt(pi) rho)),  sigma_eff^2 = sigma^2 + 1/12,
and both against the Fisher information of the rendered 2D image itself: a
disc of radius rho blurred by a Gaussian PSF, every pixel integrated over its
area (8 x 8 sub-samples), optionally clipped at 255, with the centre, the
radius, the blur, the background and the step all free.
"""
import numpy as np
from math import erf, pi, sqrt

CONTRAST, AMBIENT, NOISE, SIGMA, FX, RADIUS_MM = 180.0, 0.35, 2.0, 1.04, 2303.0, 14.0

_t = np.linspace(0.0, 60.0, 6001)
_dt = _t[1] - _t[0]


LIMB = ((0.5, 1.0), (1.5, -1 / 4), (2.5, -1 / 32), (3.5, -1 / 128))


def g(x, sig, rho):
    out = np.zeros(len(x))
    for p, c in LIMB:
        out += c * (sig / rho) ** (p - 0.5) * np.array(
            [np.sum(_t**p * np.exp(-0.5 * (v - _t) ** 2)) * _dt / sqrt(2 * pi) for v in x])
    return out


def model(theta, d, rho):
    shift, sig, bg, a, b = theta
    x = (shift - d) / sig
    return bg + a * 0.5 * (1 + np.vectorize(erf)(x / sqrt(2))) + b * np.sqrt(sig) * g(x, sig, rho)


def reaches(rho):
    """The pipeline's automatic reach (src/measure/pipeline.cpp): 0.4 rho inside
    within [6, 24] px and at most 0.6 rho; outside, the ROI's margin (pad
    12 + 0.08 rho, less 3 px), at least 4 px and at most the inside reach."""
    reach_in = min(min(max(0.4 * rho, 6.0), 24.0), 0.6 * rho)
    return reach_in, min(max(9.0 + 0.08 * rho, 4.0), reach_in)


def crb_shift(rho, reach_in, reach_out, fixed=()):
    theta = np.array([0.0, SIGMA, 20.0, AMBIENT * CONTRAST, (1 - AMBIENT) * CONTRAST * sqrt(2 / rho)])
    d = np.arange(-reach_in, reach_out, 0.1) + 0.05
    pixels = 2 * pi * (rho + d) * 0.1  # per 0.1 px of distance, all round the circumference
    jac = np.zeros((d.size, 5))
    for k in range(5):
        h = 1e-5 * max(1.0, abs(theta[k]))
        up, dn = theta.copy(), theta.copy()
        up[k] += h
        dn[k] -= h
        jac[:, k] = (model(up, d, rho) - model(dn, d, rho)) / (2 * h)
    fisher = (jac.T * pixels) @ jac / NOISE**2
    free = [k for k in range(5) if k not in fixed]
    return sqrt(np.linalg.inv(fisher[np.ix_(free, free)])[0, 0])


def main():
    print("| Z (mm) | image radius (px) | reach in / out (px) | CRB sd(size), all free (px) | range sd (mm) | "
          "CRB with the photometry (A, B) known (px) |")
    print("|---|---|---|---|---|---|")
    for z in (250.0, 400.0, 600.0):
        rho = FX * RADIUS_MM / z
        reach_in, reach_out = reaches(rho)
        sd = crb_shift(rho, reach_in, reach_out)
        print(f"| {z:.0f} | {rho:.0f} | {reach_in:.1f} / {reach_out:.1f} | {sd:.4f} | {z * sd / rho:.4f} | "
              f"{crb_shift(rho, reach_in, reach_out, fixed=(3, 4)):.4f} |")


_erfc = np.vectorize(lambda t: 1.0 - erf(t))


def fisher_2d(rho, sig, contrast, noise, bg=20.0, clip=False, levels_free=False):
    """sd of the radius and of one centre coordinate from the Fisher
    information of the rendered image: pixel means of a disc of radius rho,
    radially blurred (sd sig) and integrated over each pixel's area (8 x 8
    sub-samples), optionally clipped to [0, 255]; centre, radius and blur free,
    and the two grey levels too if levels_free (else known: they are measured
    on thousands of flat pixels). Only pixels within 6 sigma + 2 px of the rim
    carry information; the others are skipped."""
    half = int(rho + 6 * sig + 4)
    cx, cy = 0.3, -0.2
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    ax = np.arange(-half, half + 1, dtype=float)
    rr = np.sqrt((ax[None, :] - cx) ** 2 + (ax[:, None] - cy) ** 2)
    iy, ix = np.nonzero(np.abs(rr - rho) < 6 * sig + 2)
    x = ax[ix][:, None, None] + sub[None, None, :] - cx
    y = ax[iy][:, None, None] + sub[None, :, None] - cy
    r = np.sqrt(x**2 + y**2)
    u = (r - rho) / sig
    phi = np.exp(-0.5 * u**2) / sqrt(2 * pi)
    step = 0.5 * _erfc(u / sqrt(2))
    mean = (bg + contrast * step).mean(axis=(1, 2))
    # d mean / d parameter, pixel-area means of the sub-sample derivatives.
    jac = [(contrast * phi / sig * x / r).mean(axis=(1, 2)),   # cx
           (contrast * phi / sig * y / r).mean(axis=(1, 2)),   # cy
           (contrast * phi / sig).mean(axis=(1, 2)),           # rho
           (contrast * phi * u / sig).mean(axis=(1, 2))]       # blur
    if levels_free:
        jac += [np.ones(mean.size), step.mean(axis=(1, 2))]
    jac = np.array(jac)
    if clip:
        jac = jac[:, (mean < 255) & (mean > 0)]
    cov = np.linalg.inv(jac @ jac.T / noise**2)
    return sqrt(cov[2, 2]), sqrt(cov[0, 0])


def step_formula(rho, sig, contrast, noise):
    return noise / contrast * sqrt(sqrt(sig**2 + 1 / 12) / (sqrt(pi) * rho))


def check_step_bound():
    print()
    print("| edge | image radius (px) | blur (px) | contrast | noise | closed form sd(rho) (px) | "
          "rendered 2D Fisher sd(rho) (px) | 2D sd(centre) / sd(rho) | 2D sd(rho), levels free in the band (px) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for rho, sig, c, s, clip in ((20, 1.0, 180, 2, False), (60, 1.0, 180, 2, False), (60, 3.0, 50, 6, False),
                                 (60, 0.5, 10, 2, False), (200, 2.0, 100, 4, False), (60, 1.0, 300, 2, True)):
        sd_r, sd_c = fisher_2d(rho, sig, c, s, clip=clip)
        sd_free, _ = fisher_2d(rho, sig, c, s, clip=clip, levels_free=True)
        label = "flat, clipped at 255 (sphere 320)" if clip else "flat step"
        print(f"| {label} | {rho} | {sig} | {c} | {s} | {step_formula(rho, sig, c, s):.5f} | {sd_r:.5f} | "
              f"{sd_c / sd_r:.3f} | {sd_free:.5f} |")


if __name__ == "__main__":
    main()
    check_step_bound()
