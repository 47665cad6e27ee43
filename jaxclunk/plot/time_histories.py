"""Time-history figures of a hill-crest run (matplotlib, Agg backend).

Every figure function is pure: it takes a scenario and an `EventSolution` (optionally a
second pair to compare against) and an output directory, writes one PNG and returns the
list of written paths. Time-history figures have two columns: the whole run on the left
and a zoom on the action (default 4–5 s: tip-out, brake tap, release, re-apply) on the
right, with the driver inputs marked as dotted vertical lines. The plotted quantities
come from `jaxclunk.plot.histories`.
"""

from __future__ import annotations

from typing import Sequence

import matplotlib
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..scenario.excitations import RAD_S_TO_RPM  # noqa: E402
from .histories import histories
from .layout import (
    COLOURS,
    DEFAULT_ZOOM,
    DPI,
    figure_grid,
    finish_figure,
    fit_y,
    label,
    mark_driver,
    out_path,
    paired,
    plot_line,
    zoom_window,
)

matplotlib.use("Agg")


# --- figures of one run ----------------------------------------------------------------
def plot_forcing(scenario, sol, out_dir, *, zoom=DEFAULT_ZOOM, name: str = "forcing") -> list[str]:
    """(a) Forcing: throttle; engine torque on the turbine (mean from the map, mean +
    third-order firing harmonics, turbine drag); road-gradient torque and road load on the
    wheel DOF; total brake torque."""
    h = histories(scenario, sol)
    window = zoom_window(scenario, zoom)
    fig, axes = figure_grid(4, window)
    plot_line(axes[0], h.t, h.throttle, color="k", label="throttle")
    axes[0, 0].set_ylabel("throttle [%]")
    plot_line(axes[1], h.t, h.engine_mean + h.engine_harmonic, color="tab:orange", lw=0.5, label="mean + firing harmonics")
    plot_line(axes[1], h.t, h.engine_mean, color="k", lw=1.4, label="mean (engine map)")
    plot_line(axes[1], h.t, h.turbine_drag, color="tab:blue", lw=1.0, label="turbine drag −D(θ̇₁ − ω̄₁)")
    axes[1, 0].set_ylabel("torque on turbine [N m]")
    plot_line(axes[2], h.t, h.gradient, color="tab:green", label="road gradient −m g sin φ r_w")
    plot_line(axes[2], h.t, np.full_like(h.t, -h.road_load), color="0.4", ls="--", label="road load (aero + rolling)")
    axes[2, 0].set_ylabel("torque on wheel [N m]")
    plot_line(axes[3], h.t, h.brake, color="tab:red", label="total brake torque (half per hub)")
    axes[3, 0].set_ylabel("brake torque [N m]")
    return finish_figure(fig, axes, scenario, window, f"Forcing of the hill crest ({label(scenario, sol)})",
                   out_path(out_dir, name), legend_at={1: (1, "upper right")})


def plot_road(scenario, sol, out_dir, *, zoom=DEFAULT_ZOOM, name: str = "road") -> list[str]:
    """(b) Road under the vehicle: elevation y(x(t)) and slope angle φ(x(t)); the crest
    (x = 0) is marked."""
    h = histories(scenario, sol)
    window = zoom_window(scenario, zoom)
    fig, axes = figure_grid(3, window, height=2.0)
    plot_line(axes[0], h.t, h.position, color="k", label="vehicle position x")
    axes[0, 0].set_ylabel("position x [m]")
    plot_line(axes[1], h.t, h.elevation, color="tab:brown", label="elevation y(x)")
    axes[1, 0].set_ylabel("elevation [m]")
    plot_line(axes[2], h.t, np.degrees(h.angle), color="tab:green", label="slope angle φ")
    axes[2, 0].set_ylabel("slope angle [deg]")
    cross = np.nonzero((h.position[:-1] < 0) & (h.position[1:] >= 0))[0]
    if cross.size:
        tc = float(h.t[cross[0] + 1])
        for ax in axes.ravel():
            ax.axvline(tc, color="tab:brown", lw=1.0, ls="--")
        axes[1, 0].annotate(f"crest x = 0 at t = {tc:.2f} s", (tc, 0.25), xycoords=("data", "axes fraction"),
                            xytext=(-6, 0), textcoords="offset points", ha="right", fontsize=8)
    return finish_figure(fig, axes, scenario, window, f"Road profile along the run ({label(scenario, sol)})", out_path(out_dir, name))


def plot_speeds(scenario, sol, out_dir, *, other=None, other_scenario=None, labels=None,
                zoom=DEFAULT_ZOOM, name: str = "speeds") -> list[str]:
    """(c) Component speeds [rpm]: engine/turbine (with its low-pass mean ω̄₁),
    transmission output (the transmission-driven DOF) and the wheel (vehicle DOF, with the
    vehicle speed on a km/h axis)."""
    runs = paired(scenario, sol, other, other_scenario, labels)
    m = scenario.model
    dofs = [
        (m.dof_index(scenario.engine_node), "engine / turbine"),
        (m.dof_index("transmission_driven"), "transmission output"),
        (m.dof_index(scenario.wheel_node), "wheel (vehicle)"),
    ]
    window = zoom_window(scenario, zoom)
    fig, axes = figure_grid(3, window)
    for k, (s, _, h, lab) in enumerate(runs):
        for row, (i, what) in enumerate(dofs):
            plot_line(axes[row], h.t, h.omega[:, i] * RAD_S_TO_RPM, color=COLOURS[k], lw=1.0, label=lab)
        plot_line(axes[0], h.t, h.mean_speed * RAD_S_TO_RPM, color=COLOURS[k], lw=0.9, ls="--",
              label=f"{lab}: low-pass mean ω̄₁")
    for row, (_, what) in enumerate(dofs):
        axes[row, 0].set_ylabel(f"{what}\nspeed [rpm]")
    r_w = float(scenario.rolling_radius)
    for col in range(axes.shape[1]):
        sec = axes[2, col].secondary_yaxis(
            "right", functions=(lambda n: n / RAD_S_TO_RPM * r_w * 3.6, lambda v: v / 3.6 / r_w * RAD_S_TO_RPM)
        )
        sec.set_ylabel("vehicle speed [km/h]")
    return finish_figure(fig, axes, scenario, window, "Component speeds", out_path(out_dir, name))


def plot_element_twist(scenario, sol, out_dir, elements: Sequence[str], *, other=None, other_scenario=None,
                       labels=None, zoom=DEFAULT_ZOOM, detail=None, detail_title: str | None = None,
                       name: str | None = None, title: str | None = None) -> list[str]:
    """Twist θ_i − θ_j [mrad] of shaft `elements` (one row each), the elastic shaft torque
    k × twist [N m] on the right-hand axis of every panel. `detail` (t_a, t_b) adds a third
    column, e.g. a few firing periods."""
    runs = paired(scenario, sol, other, other_scenario, labels)
    m = scenario.model
    window = zoom_window(scenario, zoom)
    cols = [w for w in (window, zoom_window(scenario, detail)) if w is not None]
    ncols = 1 + len(cols)
    fig, axes = plt.subplots(
        len(elements), ncols, figsize=(13.0 if ncols < 3 else 15.0, 1.0 + (2.8 if len(elements) > 1 else 3.6) * len(elements)),
        sharex="col", squeeze=False, constrained_layout=True,
    )
    for row, ename in enumerate(elements):
        i = m.element_index(ename)
        k_el = float(m.elements[i].stiffness)
        for k, (_, _, h, lab) in enumerate(runs):
            plot_line(axes[row], h.t, h.x[:, i] * 1e3, color=COLOURS[k], lw=0.7 if k == 0 else 0.6,
                  alpha=1.0 if k == 0 else 0.8, label=lab)
        axes[row, 0].set_ylabel(f"{ename.replace('_', ' ')}\ntwist [mrad]")
        for col in range(axes.shape[1]):
            sec = axes[row, col].secondary_yaxis(
                "right", functions=(lambda v, k_el=k_el: v * 1e-3 * k_el, lambda T, k_el=k_el: T / k_el * 1e3)
            )
            sec.set_ylabel("shaft torque k·twist [N m]", fontsize=8)
    t0, t1 = float(scenario.t0), float(scenario.t1)
    for row in range(axes.shape[0]):
        axes[row, 0].set_xlim(t0, t1)
        for col, w in enumerate(cols, start=1):
            axes[row, col].set_xlim(*w)
            fit_y(axes[row, col], w)
        for ax in axes[row]:
            ax.grid(True, alpha=0.3)
    mark_driver(axes[:, : 1 + (window is not None)], scenario, window)
    for col in range(axes.shape[1]):
        axes[-1, col].set_xlabel("time t [s]")
    axes[0, 0].set_title("whole run", fontsize=10)
    for col, w in enumerate(cols, start=1):
        text = f"zoom {w[0]:g}–{w[1]:g} s"
        if detail_title and col == len(cols) and detail is not None and zoom_window(scenario, detail) is not None:
            text = f"{text}: {detail_title}"
        axes[0, col].set_title(text, fontsize=10)
    axes[0, 0].legend(fontsize=8, loc="best", framealpha=0.85)
    names = ", ".join(e.replace("_", " ") for e in elements)
    fig.suptitle(title or f"Twist of the {names}", fontsize=12)
    path = out_path(out_dir, name or "twist_" + "_".join(elements))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return [str(path)]


def plot_input_shaft_twist(scenario, sol, out_dir, *, other=None, other_scenario=None, labels=None,
                           zoom=DEFAULT_ZOOM, detail=(3.90, 3.95), name: str = "input_shaft_twist") -> list[str]:
    """(d) Input-shaft twist: carries the firing harmonics (order 3 of the crank angle,
    ~100 Hz at 2000 rpm); `detail` shows a few firing periods, titled with the firing
    frequency there."""
    note = None
    win = zoom_window(scenario, detail)
    if win is not None:
        h = histories(scenario, sol)
        sel = (h.t >= win[0]) & (h.t <= win[1])
        if sel.any():
            speed = float(np.mean(h.omega[sel, scenario.model.dof_index(scenario.engine_node)]))
            f = float(scenario.harmonics.order) * speed / (2 * np.pi)
            note = f"firing order {float(scenario.harmonics.order):g} at {speed * RAD_S_TO_RPM:.0f} rpm = {f:.0f} Hz"
    return plot_element_twist(
        scenario, sol, out_dir, ["input_shaft"], other=other, other_scenario=other_scenario, labels=labels,
        zoom=zoom, detail=detail, detail_title=note, name=name, title="Input-shaft twist (turbine → clutch drum): firing harmonics",
    )


def plot_driveshaft_twist(scenario, sol, out_dir, *, other=None, other_scenario=None, labels=None,
                          zoom=DEFAULT_ZOOM, name: str = "driveshaft_twist") -> list[str]:
    """(e) Right and left driveshaft twist (ring gear → hubs): the axle modes (~30 Hz)."""
    return plot_element_twist(
        scenario, sol, out_dir, ["right_driveshaft", "left_driveshaft"], other=other,
        other_scenario=other_scenario, labels=labels, zoom=zoom, name=name,
        title="Driveshaft twist (ring gear → wheel hubs)",
    )


def plot_output_shaft_twist(scenario, sol, out_dir, *, other=None, other_scenario=None, labels=None,
                            zoom=DEFAULT_ZOOM, name: str = "output_shaft_twist") -> list[str]:
    """(g) Output-shaft twist (transmission driven gear → universal joint), typically
    high vs low drag."""
    return plot_element_twist(
        scenario, sol, out_dir, ["output_shaft"], other=other, other_scenario=other_scenario, labels=labels,
        zoom=zoom, name=name, title="Output-shaft twist (transmission output → universal joint)",
    )


def plot_mesh_displacement(scenario, sol, out_dir, *, other=None, other_scenario=None, labels=None,
                           zoom=DEFAULT_ZOOM, name: str = "mesh_displacement") -> list[str]:
    """(f) Relative displacement x = r_a θ_a − r_b θ_b [mm] in each lash mesh with the
    clearance band |x| < δ/2 shaded and the clunk events (bursts of contact onsets,
    `jaxclunk.metrics.exact.group_bursts`) marked on the flank they strike; one row per
    mesh and run (e.g. high and low drag), so the runs do not hide each other."""
    from ..metrics.exact import group_bursts

    runs = paired(scenario, sol, other, other_scenario, labels)
    m = scenario.model
    window = zoom_window(scenario, zoom)
    t0, t1 = float(scenario.t0), float(scenario.t1)
    fig, axes = figure_grid(len(m.lash_elements) * len(runs), window, height=2.0)
    row = 0
    for j, i in enumerate(m.lash_elements):
        half = 0.5 * float(m.elements[i].lash) * 1e3
        for k, (s, x_sol, h, lab) in enumerate(runs):
            mesh = x_sol.mesh_names[j]
            trans = [tr for tr in x_sol.transitions if tr.mesh == mesh]
            onsets = [tr for tr in trans if tr.is_onset]
            seps = [tr.t for tr in trans if tr.is_separation]
            events = group_bursts([{"t": tr.t, "velocity": abs(tr.velocity)} for tr in onsets])
            flank = {tr.t: (half if tr.after > 0 else -half) for tr in onsets}
            xm = h.x[:, i] * 1e3
            for col, ax in enumerate(axes[row]):
                ax.axhspan(-half, half, color="0.88", zorder=0, label=f"clearance |x| < δ/2 = {half:g} mm" if col == 0 else None)
                for edge in (-half, half):  # data lines, so the zoom keeps the whole band in view
                    ax.plot([t0, t1], [edge, edge], color="0.45", lw=0.7, zorder=1)
            plot_line(axes[row], h.t, xm, color=COLOURS[k], lw=0.9, label=f"x, {lab}")
            if events:
                te = np.array([ev["t"] for ev in events])
                ye = np.array([flank[ev["t"]] for ev in events])
                for col, ax in enumerate(axes[row]):
                    ax.plot(te, ye, "v", ms=6, color="k", zorder=3,
                            label=f"clunk events: {len(events)} ({len(onsets)} impacts)" if col == 0 else None)
            first = f"first separation {seps[0]:.3f} s" if seps else "no separation"
            reached = "coast flank reached" if np.any(xm <= -half) else "coast flank never reached"
            axes[row, -1].text(
                0.99, 0.05, f"{first}\nmin x = {xm.min():.2f} mm: {reached}",
                transform=axes[row, -1].transAxes, fontsize=8, va="bottom", ha="right",
                bbox=dict(fc="white", ec="none", alpha=0.8),
            )
            axes[row, 0].set_ylabel(f"{mesh.replace('_', ' ')}\nx [mm]")
            row += 1
    return finish_figure(fig, axes, scenario, window,
                   "Relative displacement in the lash meshes (drive flank at +δ/2, coast flank at −δ/2)",
                   out_path(out_dir, name), legend_at={r: (0, "lower left") for r in range(row)})


# --- the crest set ---------------------------------------------------------------------
def write_simulation_figures(scenario, sol, out_dir, *, other=None, other_scenario=None, labels=None,
                             zoom=DEFAULT_ZOOM) -> list[str]:
    """Figures (a)–(g) of one solution, optionally overlaid with a second one."""
    kw = dict(other=other, other_scenario=other_scenario, zoom=zoom)
    if labels is not None:
        kw["labels"] = labels
    paths: list[str] = []
    paths += plot_forcing(scenario, sol, out_dir, zoom=zoom)
    paths += plot_road(scenario, sol, out_dir, zoom=zoom)
    paths += plot_speeds(scenario, sol, out_dir, **kw)
    paths += plot_input_shaft_twist(scenario, sol, out_dir, **kw)
    paths += plot_driveshaft_twist(scenario, sol, out_dir, **kw)
    paths += plot_mesh_displacement(scenario, sol, out_dir, **kw)
    paths += plot_output_shaft_twist(scenario, sol, out_dir, **kw)
    return paths


def write_crest_figures(high, low, scenario_high, scenario_low, out_dir, *, zoom=DEFAULT_ZOOM) -> list[str]:
    """All hill-crest figures (a)–(g) for a high-drag and a low-drag solution."""
    return write_simulation_figures(scenario_high, high, out_dir, other=low, other_scenario=scenario_low, zoom=zoom)
