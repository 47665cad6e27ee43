"""Figures: time histories of a solve (computed through the dynamics), mode shapes, sweep
heat maps, sensitivity maps and the convergence of Sobol' indices.
"""

from .histories import Histories as Histories, histories as histories
from .time_histories import (
    plot_forcing as plot_forcing,
    plot_road as plot_road,
    plot_speeds as plot_speeds,
    plot_element_twist as plot_element_twist,
    plot_input_shaft_twist as plot_input_shaft_twist,
    plot_driveshaft_twist as plot_driveshaft_twist,
    plot_output_shaft_twist as plot_output_shaft_twist,
    plot_mesh_displacement as plot_mesh_displacement,
    write_simulation_figures as write_simulation_figures,
    write_crest_figures as write_crest_figures,
)
from .modes import plot_mode_shapes as plot_mode_shapes
from .maps import plot_sweep_heatmap as plot_sweep_heatmap, plot_sensitivity_map as plot_sensitivity_map
from .indices import plot_sobol_convergence as plot_sobol_convergence
