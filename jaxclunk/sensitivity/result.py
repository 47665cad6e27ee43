"""The result of a sensitivity: `Sensitivity`.

Per metric: its value, its gradient ∂m/∂p over the parameters, the elasticities
e_i = (p_i / m) ∂m/∂p_i, the solver's result code and steps, and for a smoothed estimate
the standard errors, whether each slope is resolved, and its effect: the change of the
expected metric across the parameter's band, 2 h ∂m̄/∂p [the metric's unit], by which the
parameters are ranked (an elasticity of an event time depends on the clock's origin; an
effect does not).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..solve.options import result_code, result_name
from .smoothing import Estimate, Smoothing, resolved


@dataclasses.dataclass(frozen=True)
class Sensitivity:
    """Value and gradient of one metric at one or many parameter points.

    `values` [n_points, n_params] are the parameter values (SI units of each parameter),
    `metric_value` [n_points] the metric, `gradient` [n_points, n_params] ∂m/∂p,
    `result` the diffrax result codes and `n_steps` the step counts, `epsilon` [m] the
    backlash smoothing width they were computed at. Failed points (result ≠
    successful) carry NaN in `metric_value` and `gradient`.

    With a `smoothing` (`jaxclunk.sensitivity.smoothing.Smoothing`), `gradient` is the derivative of
    the expected metric under its jitter, and `estimate` (`jaxclunk.sensitivity.smoothing.Estimate`,
    arrays [n_points, n_params]) holds its `standard_error`, the `chaotic` flags (the
    pointwise derivative is dominated by the roughness there), the metric's roughness and
    the pathwise and zeroth-order estimates; `pointwise` is the raw derivative at the
    point where the estimator took tangents (None for the zeroth-order one; `mode` is
    then "none"), and `half_width` [n_points, n_params] the half-width h of each
    parameter's jitter [its unit] (its tolerance band, or σ |p| at a relative scale).
    Without a smoothing, `gradient` is the pointwise derivative and those fields are None.
    """

    metric: str
    names: tuple[str, ...]
    values: np.ndarray
    metric_value: np.ndarray
    gradient: np.ndarray
    result: np.ndarray
    n_steps: np.ndarray
    mode: str
    epsilon: float
    smoothing: Smoothing | None = None
    estimate: Estimate | None = None
    pointwise: np.ndarray | None = None
    half_width: np.ndarray | None = None

    def __post_init__(self):
        if self.smoothing is not None and self.half_width is None:  # the jitter's half-widths at the points
            object.__setattr__(self, "half_width", self.smoothing.half_widths(self.names, self.values))

    @property
    def effect(self) -> np.ndarray | None:
        """[n_points, n_params] the change of the expected metric across each parameter's
        band, from p − h to p + h: 2 h ∂m̄/∂p [the metric's unit] (None without smoothing)."""
        return None if self.half_width is None else 2 * self.half_width * self.gradient

    @property
    def effect_error(self) -> np.ndarray | None:
        """Standard error of `effect` [the metric's unit] (None without smoothing)."""
        return None if self.half_width is None else 2 * self.half_width * self.standard_error

    @property
    def standard_error(self) -> np.ndarray | None:
        """[n_points, n_params] standard error of `gradient` (None without smoothing)."""
        return None if self.estimate is None else self.estimate.standard_error

    @property
    def expected_value(self) -> np.ndarray | None:
        """[n_points] the expected metric under the jitter (the regression's intercept;
        None without smoothing), with `expected_error` its standard error."""
        return None if self.estimate is None else self.estimate.expected

    @property
    def expected_error(self) -> np.ndarray | None:
        return None if self.estimate is None else self.estimate.expected_se

    @property
    def roughness(self) -> np.ndarray | None:
        """[n_points, n_params] R of the metric over the jitter (`jaxclunk.sensitivity.smoothing`:
        ≈ 0 smooth, ≈ 1 chaotic; per parameter in the separate design, one for all in the
        joint one; None without smoothing)."""
        return None if self.estimate is None else self.estimate.roughness

    @property
    def chaotic(self) -> np.ndarray | None:
        """[n_points, n_params] the pointwise derivative is chaos-dominated (None without smoothing)."""
        return None if self.estimate is None else self.estimate.chaotic

    @property
    def ok(self) -> np.ndarray:
        return self.result == result_code("successful")

    @property
    def elasticity(self) -> np.ndarray:
        """∂ ln m / ∂ ln p = (p / m) ∂m/∂p [-]; NaN where m = 0."""
        return self._relative(self.gradient)

    @property
    def elasticity_error(self) -> np.ndarray | None:
        """Standard error of the elasticity (p / |m|) SE [-] (None without smoothing)."""
        return None if self.standard_error is None else np.abs(self._relative(self.standard_error))

    def _relative(self, g):
        m = self.metric_value[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(m != 0, g * self.values / m, np.nan)

    @property
    def significant(self) -> np.ndarray | None:
        """|gradient| > 2 standard errors: the sign is resolved (None without smoothing)."""
        return None if self.standard_error is None else np.abs(self.gradient) > 2 * self.standard_error

    @property
    def resolved(self) -> np.ndarray | None:
        """[n_points, n_params] the sensitivity is resolved from 0 jointly over the
        parameters of its point (`jaxclunk.sensitivity.smoothing.resolved`: Holm, family-wise 5 %, on
        Student's t with the fit's residual degrees of freedom);
        None without smoothing."""
        if self.standard_error is None:
            return None
        return resolved(self.gradient, self.standard_error, self.smoothing.dof(len(self.names)))

    def failures(self) -> list[dict]:
        return [
            {"index": int(i), "result": result_name(self.result[i]), **dict(zip(self.names, self.values[i]))}
            for i in np.flatnonzero(~self.ok)
        ]

    def ranked(self, point: int = 0) -> list[dict]:
        """Rows {parameter, value, gradient, elasticity, and with a smoothing half_width,
        effect, effect_error, standard_error, elasticity_error, pointwise (None without
        tangents), chaotic, significant, resolved, roughness, separation} of one point,
        most influential first: with a smoothing by |effect| (the change of the expected
        metric across the band), the resolved parameters first (an unresolved one's place is
        noise); without, by |elasticity|; undefined ones last. `separation` is how far the
        row's |effect| lies above the next row's, in combined standard errors (None for the
        last row): at ≤ `SEPARATED` another seed may swap the two."""
        e = self.elasticity[point]
        smoothed = self.smoothing is not None
        if smoothed:  # each derived array once, not once per parameter
            h, eff, eff_se, se, e_se, chaotic, significant, res, rough = (
                a[point] for a in (self.half_width, self.effect, self.effect_error, self.standard_error,
                                   self.elasticity_error, self.chaotic, self.significant, self.resolved,
                                   self.roughness))
        rows = []
        for i, n in enumerate(self.names):
            row = {"parameter": n, "value": float(self.values[point, i]), "gradient": float(self.gradient[point, i]),
                   "elasticity": float(e[i])}
            if smoothed:
                row.update(half_width=float(h[i]), effect=float(eff[i]), effect_error=float(eff_se[i]),
                           standard_error=float(se[i]), elasticity_error=float(e_se[i]),
                           pointwise=None if self.pointwise is None else float(self.pointwise[point, i]),
                           chaotic=bool(chaotic[i]), significant=bool(significant[i]), resolved=bool(res[i]),
                           roughness=float(rough[i]))
            rows.append(row)
        key = "effect" if smoothed else "elasticity"
        rows = sorted(rows, key=lambda r: (not r.get("resolved", True),
                                           -abs(r[key]) if np.isfinite(r[key]) else np.inf))
        if smoothed:
            for r, after in zip(rows, rows[1:] + [None]):
                r["separation"] = None if after is None else _separation(r, after)
        return rows

    def ranking(self, point: int = 0) -> list[dict]:
        """The ranked rows as `--json` gives them: {name, effect, standard_error (of the
        effect), resolved, separation}, the effect in the metric's unit (None where undefined)."""
        if self.smoothing is None:
            raise ValueError("sensitivity: a ranking by effect needs a smoothing (the band); this is pointwise")
        num = lambda x: None if x is None or not np.isfinite(x) else float(x)  # noqa: E731
        return [{"name": r["parameter"], "effect": num(r["effect"]), "standard_error": num(r["effect_error"]),
                 "resolved": r["resolved"], "separation": num(r["separation"])} for r in self.ranked(point)]

    def table(self, point: int = 0, top: int | None = None) -> str:
        """The ranked table of one point as text. With a smoothing the columns are each
        parameter's band ± h, its effect across the band with its standard error, the
        elasticity and the metric's roughness R; "≈ next" marks a row whose |effect| is
        within `SEPARATED` combined standard errors of the next one's (another seed may
        swap them), and a last line says whether the resolved set (or with `top`, the top
        `top`) is set apart from the rest that way."""
        ranked = self.ranked(point)
        rows = ranked[:top]
        how = f"{self.mode} mode"
        tangents = self.pointwise is not None
        smoothed = self.smoothing is not None
        if smoothed:
            sm = self.smoothing
            how = (f"expected under a {self._scale_text()} {sm.design} jitter, {sm.samples_for(len(self.names))} "
                   f"samples, {sm.estimator} estimator; {int(self.resolved[point].sum())} of {len(self.names)} "
                   f"parameters resolved (Holm, family-wise 5 %), the others ranked by noise")
        lines = [
            f"{self.metric} = {self.metric_value[point]:.6g}  ({how}, ε = {self.epsilon:g} m, "
            f"{result_name(self.result[point])}, {int(self.n_steps[point])} steps)",
            f"{'rank':>4}  {'parameter':<34} {'value':>12} "
            + (f"{'± band':>11} {'effect':>11}  ± s.e.     {'elasticity':>10}     R" if smoothed
               else f"{'dm/dp':>13} {'elasticity':>11}")
            + ("  pointwise dm/dp" if tangents else ""),
        ]
        for k, r in enumerate(rows, 1):
            line = f"{k:>4}  {r['parameter']:<34} {r['value']:>12.5g} "
            if smoothed:
                flag = " chaotic" if r["chaotic"] else ""
                sig = ("" if r["resolved"] else " (not resolved among all)" if r["significant"]
                       else " (sign not significant)")
                pointwise = f" {r['pointwise']:>11.4g}" if tangents else ""
                near = "" if r["separation"] is None or _settled(r["separation"]) else " ≈ next"
                line += (f"{r['half_width']:>11.4g} {r['effect']:>11.4g}  ±{r['effect_error']:<8.3g} "
                         f"{r['elasticity']:>10.3g} {r['roughness']:5.2f}{pointwise}{flag}{sig}{near}")
            else:
                line += f"{r['gradient']:>13.5g} {r['elasticity']:>11.4g}"
            lines.append(line)
        if smoothed:
            n_resolved = int(self.resolved[point].sum())
            cut = top if top is not None else n_resolved
            if 0 < cut < len(ranked):
                z = ranked[cut - 1]["separation"]
                settled = _settled(z)
                what = f"the top {cut}" if top is not None else f"the {cut} resolved parameter(s)"
                lines.append(
                    f"{what} {'are' if settled else 'are NOT'} set apart at these samples: |effect| of rank {cut} "
                    f"exceeds rank {cut + 1}'s by {z:.2g} combined s.e." + ("" if settled else (
                        f" (≤ {SEPARATED:g}: another seed may rank them the other way; more samples)")))
        return "\n".join(lines)

    def _scale_text(self) -> str:
        sm = self.smoothing
        if sm.at_bands:
            return f"{sm.distribution} tolerance-band"
        if isinstance(sm.scale, dict):
            return "per-parameter (" + ", ".join(f"{k} {v:g}" for k, v in sm.scale.items()) + f", else {sm.default:g})"
        return f"{100 * sm.scale:g} %"

    def to_json(self, point: int = 0) -> dict:
        """{"metric", "value", "gradients": {p: dm/dp}, "elasticities": {p: e}} (None
        where a number is undefined), plus the solver status; with a smoothing also
        "standard_errors" {p: s.e. of dm/dp}, "smoothing" {scale, samples, estimator, seed,
        design}, "roughness" {p: R of the metric over the jitter}, "expected_value" with its
        "expected_error", "chaotic" and "resolved" {p: bool}, "half_widths" {p: h}, "effects" {p:
        2 h dm/dp} and "ranking" (`ranking`), and for the estimators with tangents "pointwise"
        {p: raw dm/dp at the point}."""
        num = lambda x: float(x) if np.isfinite(x) else None  # noqa: E731
        e = self.elasticity[point]
        out = {
            "metric": self.metric,
            "value": num(self.metric_value[point]),
            "gradients": {n: num(self.gradient[point, i]) for i, n in enumerate(self.names)},
            "elasticities": {n: num(e[i]) for i, n in enumerate(self.names)},
            "mode": self.mode,
            "epsilon": self.epsilon,
            "solver": {"result": result_name(self.result[point]), "n_steps": int(self.n_steps[point])},
        }
        if self.smoothing is not None:
            out["standard_errors"] = {n: num(self.standard_error[point, i]) for i, n in enumerate(self.names)}
            out["smoothing"] = self.smoothing.to_json(len(self.names))
            out["roughness"] = {n: num(self.roughness[point, i]) for i, n in enumerate(self.names)}
            out["expected_value"] = num(self.expected_value[point])
            out["expected_error"] = num(self.expected_error[point])
            if self.pointwise is not None:
                out["pointwise"] = {n: num(self.pointwise[point, i]) for i, n in enumerate(self.names)}
            out["chaotic"] = {n: bool(self.chaotic[point, i]) for i, n in enumerate(self.names)}
            out["resolved"] = {n: bool(self.resolved[point, i]) for i, n in enumerate(self.names)}
            out["half_widths"] = {n: num(self.half_width[point, i]) for i, n in enumerate(self.names)}
            out["effects"] = {n: num(self.effect[point, i]) for i, n in enumerate(self.names)}
            out["ranking"] = self.ranking(point)
        return out


#: Separation (combined standard errors) past which two adjacent ranks count as settled.
SEPARATED = 2.0


def _settled(z) -> bool:
    return z is not None and bool(np.isfinite(z)) and z > SEPARATED


def _separation(row: dict, after: dict) -> float:
    """(|E| − |E'|) / √(s.e.² + s.e.'²) of two ranked rows: how far apart their |effects|
    are in combined standard errors (NaN where either is undefined)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = abs(row["effect"]) - abs(after["effect"])
        return float(gap / np.hypot(row["effect_error"], after["effect_error"]))


def to_sensitivities(metrics, computed, single, names, values, value, grad, result, n_steps, mode, epsilon):
    """Sensitivity (or {metric: Sensitivity}) from the batched outputs: value
    [n_points, n_computed], grad [n_points, n_computed, n_params]."""
    result = np.atleast_1d(np.asarray(result)).astype(int)
    ok = result == result_code("successful")
    value = np.where(ok[:, None], np.asarray(value, dtype=float).reshape(len(result), -1), np.nan)
    grad = np.where(ok[:, None, None], np.asarray(grad, dtype=float).reshape(len(result), len(computed), -1), np.nan)
    n_steps = np.atleast_1d(np.asarray(n_steps))
    out = {
        m: Sensitivity(m, names, np.atleast_2d(values), value[:, computed.index(m)],
                       grad[:, computed.index(m), :], result, n_steps, mode, epsilon)
        for m in metrics
    }
    return out[metrics[0]] if single else out
