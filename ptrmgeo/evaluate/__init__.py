"""Judge terrain generators: per-DEM realism, nearest real terrain, physical measures, and
set distances to real terrain with bootstrap intervals (``ptrmgeo evaluate``).

>>> from ptrmgeo.evaluate import evaluate, write_report, load_height_map
"""

from ptrmgeo.evaluate.api import Evaluation, evaluate
from ptrmgeo.evaluate.inputs import load_height_map, parse_length
from ptrmgeo.evaluate.report import write_report
from ptrmgeo.evaluate.stats import bootstrap_distance, compare, energy_distance

__all__ = ["Evaluation", "bootstrap_distance", "compare", "energy_distance", "evaluate",
           "load_height_map", "parse_length", "write_report"]
