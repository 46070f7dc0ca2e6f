"""Figures of forms, histograms, PTRM maps, scores and fits: the public name of
:mod:`ptrmgeo.reports.plot`, where they are defined (the reports-and-figures layer)."""

from ptrmgeo.reports.plot import (
    crs_label,
    forms_colormap,
    forms_figure,
    hillshade_for,
    map_axes,
    plot_coefficients,
    plot_forms,
    plot_histogram,
    plot_observed_predicted,
    plot_ptrm_map,
    plot_scores,
    ptrm_map_figure,
)

__all__ = ["crs_label", "forms_colormap", "forms_figure", "hillshade_for", "map_axes",
           "plot_coefficients", "plot_forms", "plot_histogram", "plot_observed_predicted",
           "plot_ptrm_map", "plot_scores", "ptrm_map_figure"]
