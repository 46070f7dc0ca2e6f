"""Realism model: real-vs-synthetic logistic regression on geomorphon log-ratios.

Modules: ``corpus`` (training windows: bundled real DEMs and every synthetic generator),
``fit`` (regularized logistic regression, grouped cross-validation), ``train`` (the
reproducible recipe behind the shipped ``realism-v1`` model), ``report`` (validation
Markdown + figures), ``diagnose`` (where a DEM's class distribution falls among real
terrain).  See docs/realism.md.
"""
