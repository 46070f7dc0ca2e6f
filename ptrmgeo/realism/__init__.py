"""Realism model: real-vs-fake logistic regression on geomorphon log-ratios.

Modules: ``corpus`` (training windows: the real DEMs of ``corpus_real.csv`` and every
fake kind), ``fit`` (regularized, weighted logistic regression, grouped cross-validation),
``train`` (the reproducible recipe behind the shipped ``realism-v2`` model), ``report``
(validation Markdown + figures), ``diagnose`` (where a DEM's class distribution falls
among real terrain), ``maps`` (window maps of stacked models).  See docs/realism.md.
"""
