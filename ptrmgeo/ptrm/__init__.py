"""PTRM: geomorphon histograms, realism models, sliding-window maps, refits.

Modules: ``histogram`` (class counts/fractions), ``prepare`` (DEM to 200 m), ``model``
(PTRMModel, presets), ``reference`` (the presets' frozen min-max reference), ``api``
(``ptrm()``), ``integral`` + ``window`` (sliding-window maps), ``fit`` (OLS refits).
See docs/ptrm.md.
"""
