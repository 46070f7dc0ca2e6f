"""Perceptual 2AFC study toolkit: design, stimuli, simulated responses, scores, statistics.

Modules: ``catalog`` (reading a study catalog, image roles), ``design`` (pairs and
participant assignments), ``render`` (stimulus images), ``simulate`` (participants
choosing from known latent realism), ``scoring`` (win score, Bradley–Terry), ``stats``
(per-category statistics, Welch t, ANOVA, Tukey HSD), ``analysis`` (t-SNE and class
plots of geomorphon fractions).  See docs/study.md.

Examples
--------
A whole simulated study in memory: 6 real (RF) and 6 synthetic (SP) images, each real
image paired with 3 synthetic ones, every pair judged by 4 simulated participants:

>>> import tempfile
>>> import pandas as pd
>>> from ptrmgeo.study.design import design_study
>>> from ptrmgeo.study.scoring import score_responses
>>> from ptrmgeo.study.simulate import latent_by_category, simulate_responses
>>> from ptrmgeo.study.stats import study_stats
>>> catalog = pd.DataFrame({"id": [f"r{i}" for i in range(6)] + [f"s{i}" for i in range(6)],
...                         "group": ["real"] * 6 + ["synthetic"] * 6,
...                         "category": ["RF"] * 6 + ["SP"] * 6})
>>> design = design_study(catalog, k=3, viewers=4, image_dir="stimuli")
>>> latent = latent_by_category(catalog, {"RF": 0.8, "SP": 0.3})
>>> responses = simulate_responses(design.pairs, design.assignments, latent)
>>> scores, rejects = score_responses(responses, design.pairs)
>>> len(scores), len(rejects)
(12, 0)
>>> with tempfile.TemporaryDirectory() as out:
...     result = study_stats(scores, catalog, out)
>>> list(result["summary"]["category"])  # sorted by mean score
['SP', 'RF']
>>> result["anova"]["p"] < 0.001
True
"""
