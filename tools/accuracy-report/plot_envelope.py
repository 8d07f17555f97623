#!/usr/bin/python3
"""Plots accuracy-report's envelope CSV: 3D error against blur, contrast, noise
and image radius, with the Cramer-Rao bound as a line (README "Accuracy").

    /usr/bin/python3 tools/accuracy-report/plot_envelope.py envelope.csv envelope.png

Each panel holds the conditions that vary one quantity from the nominal scene
(blur 1 px, contrast 180, noise 2, image radius 60 px, flat bright sphere):
sphered's mean 3D error of the valid spheres (dots: every sphere), the two
peers' means, and the mean Cramer-Rao RMS 3D error of the same spheres.
"""
import csv
import math
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def mean(v):
    v = [x for x in v if x is not None and math.isfinite(x) and x >= 0]
    return sum(v) / len(v) if v else float("nan")


def main(src, dst):
    rows = list(csv.DictReader(open(src)))
    f = lambda r, k: float(r[k]) if r[k] not in ("", "nan", "-nan") else float("nan")
    panels = [("blur", "blur_px", "blur sigma (px)", False), ("contrast", "contrast", "step contrast (grey levels)", True),
              ("noise", "noise", "noise sigma (grey levels)", True), ("radius", "image_radius_px", "image radius (px)", True)]
    fig, axes = plt.subplots(1, 4, figsize=(18, 4.6))
    for ax, (axis, key, label, logx) in zip(axes, panels):
        groups = defaultdict(list)
        for r in rows:
            # The nominal scene belongs on every axis; backlit / Lambert rows only on their own.
            if r["axis"] == axis and r["look"] == "bright" or r["axis"] == "nominal":
                x = f(r, key) if axis != "radius" else float(r["axis_value"]) if r["axis"] == axis else 60.0
                groups[x].append(r)
        xs = sorted(groups)
        ours = [mean([f(r, "error_3d_mm") for r in groups[x] if r["valid"] == "1"]) for x in xs]
        bound = [mean([f(r, "bound_3d_mm") for r in groups[x]]) for x in xs]
        ocv = [mean([f(r, "opencv_error_3d_mm") for r in groups[x]]) for x in xs]
        gm = [mean([f(r, "gradmax_error_3d_mm") for r in groups[x]]) for x in xs]
        for x in xs:
            pts = [f(r, "error_3d_mm") for r in groups[x] if r["valid"] == "1"]
            ax.scatter([x] * len(pts), pts, s=6, color="tab:green", alpha=0.35)
        ax.plot(xs, bound, "k-", lw=2, label="Cramer-Rao bound (RMS 3D)")
        ax.plot(xs, ours, "o-", color="tab:green", label="sphered (mean of valid)")
        ax.plot(xs, ocv, "s--", color="tab:red", label="plain OpenCV (mean)")
        ax.plot(xs, gm, "^--", color="tab:blue", label="gradient-max prototype (mean)")
        ax.set_yscale("log")
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("3D centre error (mm)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle("sphered over the envelope: 3D error against blur, contrast, noise and image radius (paper camera, 28 mm ball, 14 mm at 10 px)")
    fig.tight_layout()
    fig.savefig(dst, dpi=110)
    print(f"plot written to {dst}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: plot_envelope.py ENVELOPE.csv OUT.png")
    main(sys.argv[1], sys.argv[2])
