"""Realism models: real-vs-fake terrain on geomorphon and height-based features.

Modules: ``corpus`` (training windows: the real DEMs of ``corpus_real.csv`` and every
fake family), ``fit`` (regularized, weighted logistic regression, grouped cross-validation),
``train`` (the recipe behind ``realism-v2``), ``open_set`` (discriminator, typicality and
gate held out by region and by fake family) and ``train_v3`` (the recipe behind the default
``realism-v3``), ``report`` / ``report_v3`` (validation Markdown + figures), ``diagnose``
(where a DEM's features fall among real terrain), ``maps`` (window maps of stacked models).
See docs/realism.md.
"""
