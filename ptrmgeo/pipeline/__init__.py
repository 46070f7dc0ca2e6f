"""Out-of-core pipelines: whole catalogs scored row by row, PTRM maps of any extent.

:mod:`ptrmgeo.pipeline.score` streams a catalog into a results table
(:func:`score_catalog`); :mod:`ptrmgeo.pipeline.maps` builds a lazy PTRM map of a mosaic
(:func:`map_dem`): projection chosen for the extent (:mod:`~ptrmgeo.pipeline.grid`),
per-block GDAL warp to the model's grid (:mod:`~ptrmgeo.pipeline.warp`), sea masked on
a coarse overview (:mod:`~ptrmgeo.pipeline.sea`), forms with the geomorphon halo
machinery, window counts from integral images, the model per window.
"""
