"""Reports and figures: the layer above the metric, the generators and the pipeline.

Everything that renders or writes a report lives here, so that the packages below it
(``synth``, ``ptrm``, ``realism``, ``pipeline``) import no plotting code:

- ``plot``: matplotlib figures of forms, histograms, PTRM maps, scores and fits
  (``ptrmgeo.plot`` is its public name);
- ``render``, ``render_settings``, ``_raster``: the study's stimulus renderer;
- ``gallery``: the gallery of every synthetic kind beside real tiles, and the table of
  ``docs/synth.md``;
- ``fit``: the report of a PTRM refit;
- ``realism``, ``realism_v3``: the reports of the realism-model training;
- ``transfer``: the before/after report of a feature transfer.

The study and evaluation toolkits (``study``, ``evaluate``) sit above this layer.
"""
