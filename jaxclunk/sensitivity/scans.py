"""Scans: a metric evaluated along one parameter, and the statistics of its line.

A scan m(p_j) over points p_j about p₀ is summarised by its least-squares line: the
slope with its classical standard error √(SS_res / (n − 2) / S_xx), the value at the
centre, the roughness R = √(SS_res / SS_tot) (0 for a straight line, ≈ 1 for noise about
a flat one: the measure behind the metric classes of `jaxclunk.metrics.names`) and the
relative spread std(m)/|mean(m)|.
"""

from __future__ import annotations

import math

import numpy as np


def line_fit(x, y) -> dict:
    """Least-squares line of y on x over the finite points: slope with its classical
    standard error √(SS_res / (n − 2) / Sxx), the value at the centre, R = √(SS_res/SS_tot),
    the relative spread std(y)/|mean(y)| and n."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    out = {"slope": math.nan, "slope_se": math.nan, "intercept": math.nan, "x0": math.nan, "R": math.nan,
           "spread": math.nan, "n": int(ok.sum())}
    if x.size < 3:
        return out
    x0 = float(np.mean(x))
    xc, yc = x - x0, y - y.mean()
    sxx = float(np.sum(xc**2))
    slope = float(np.sum(xc * yc) / sxx)
    ss_res = float(np.sum((yc - slope * xc) ** 2))
    ss_tot = float(np.sum(yc**2))
    scale = abs(float(y.mean()))
    out.update(slope=slope, slope_se=math.sqrt(ss_res / (x.size - 2) / sxx), intercept=float(y.mean()), x0=x0,
               R=math.sqrt(ss_res / ss_tot) if ss_tot > 0 else math.nan,
               spread=float(np.std(y)) / scale if scale > 0 else float(np.std(y)))
    return out
