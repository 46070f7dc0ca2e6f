"""GeomorphonParams: GRASS defaults, validation, GRASS options, JSON and CLI round trips."""

from __future__ import annotations

import argparse
import dataclasses
import json

import pytest

from ptrmgeo.errors import ParameterError
from ptrmgeo.params import COMPARISONS, GeomorphonParams


def test_defaults_are_grass_and_the_geomorphons_signature():
    import inspect

    from ptrmgeo.geomorphon.api import geomorphons

    p = GeomorphonParams()
    assert p.to_dict() == {"search": 3, "skip": 0, "flat": 1.0, "dist": 0.0,
                           "comparison": "anglev1", "units": "cells", "extended": False}
    # geomorphons() takes the value or its keywords; the defaults live in GeomorphonParams
    sig = inspect.signature(geomorphons).parameters
    assert sig["params"].default is None
    assert {n: sig[n].default for n in GeomorphonParams.names()} == dict.fromkeys(p.names())
    assert all(sig[n].kind is inspect.Parameter.KEYWORD_ONLY for n in p.names())
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.search = 5  # type: ignore[misc]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"search": 0}, "search must be >= 1"),
    ({"search": 2.5}, "search must be an integer"),
    ({"search": True}, "search must be an integer"),
    ({"skip": -1}, "skip must be >= 0"),
    ({"search": 4, "skip": 4}, "must be smaller than search"),
    ({"flat": 0}, "flat must be a positive angle"),
    ({"flat": float("nan")}, "flat must be a positive angle"),
    ({"dist": -1.0}, "dist must be >= 0"),
    ({"comparison": "anglev3"}, "unknown comparison 'anglev3'"),
    ({"units": "feet"}, "units must be 'cells' or 'meters'"),
    ({"extended": 1}, "extended must be true or false"),
])
def test_invalid_values_are_refused_with_the_name(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        GeomorphonParams(**kwargs)


def test_values_are_normalised():
    p = GeomorphonParams(search=10.0, skip=2, flat=2, dist=5, units="metres")
    assert (p.search, p.flat, p.dist, p.units) == (10, 2.0, 5.0, "meters")
    assert isinstance(p.search, int) and isinstance(p.flat, float)


def test_grass_options():
    assert GeomorphonParams().grass_options() == [
        "search=3", "skip=0", "flat=1.0", "dist=0.0", "comparison=anglev1"]
    p = GeomorphonParams(search=500, skip=100, flat=0.5, dist=250.0,
                         comparison="anglev2_distance", units="meters", extended=True)
    assert p.grass_options() == ["search=500", "skip=100", "flat=0.5", "dist=250.0",
                                 "comparison=anglev2_distance", "-m", "-e"]


def test_json_round_trip_and_unknown_keys():
    p = GeomorphonParams(search=7, skip=1, flat=1.5, comparison="anglev2", extended=True)
    assert GeomorphonParams.from_json(p.to_json()) == p
    assert json.loads(p.to_json())["search"] == 7
    assert GeomorphonParams.from_dict({"search": 7}).skip == 0
    with pytest.raises(ParameterError, match="unknown geomorphon parameter.*radius"):
        GeomorphonParams.from_dict({"radius": 3})
    with pytest.raises(ParameterError, match="not JSON"):
        GeomorphonParams.from_json("{search: 3")
    assert p.replace(search=9) == GeomorphonParams(**{**p.to_dict(), "search": 9})


def test_cli_options_are_generated_from_the_fields():
    ap = argparse.ArgumentParser()
    GeomorphonParams.add_arguments(ap)
    assert GeomorphonParams.from_args(ap.parse_args([])) == GeomorphonParams()
    args = ap.parse_args(["--search", "12", "--skip", "2", "--flat", "2.5", "--dist", "4",
                          "--comparison", "anglev2", "-m", "-e"])
    assert GeomorphonParams.from_args(args) == GeomorphonParams(
        search=12, skip=2, flat=2.5, dist=4.0, comparison="anglev2", units="meters",
        extended=True)
    action = next(a for a in ap._actions if a.dest == "comparison")
    assert tuple(action.choices) == COMPARISONS
    assert "(default 3)" in next(a for a in ap._actions if a.dest == "search").help
    with pytest.raises(SystemExit):
        ap.parse_args(["--comparison", "nope"])


def test_unset_options_overlay_on_a_base():
    ap = argparse.ArgumentParser()
    GeomorphonParams.add_arguments(ap, unset=True)
    base = GeomorphonParams(search=10, flat=2.0)
    assert GeomorphonParams.from_args(ap.parse_args([]), base=base) == base
    got = GeomorphonParams.from_args(ap.parse_args(["--skip", "3"]), base=base)
    assert got == base.replace(skip=3)


def test_of_takes_a_value_a_mapping_or_keywords_and_checks_them_once():
    p = GeomorphonParams(search=10, flat=2)
    assert GeomorphonParams.of() == GeomorphonParams()
    assert GeomorphonParams.of(p) is p
    assert GeomorphonParams.of({"search": 10, "flat": 2}) == p
    assert GeomorphonParams.of(p, skip=None, dist=1) == p.replace(dist=1)
    assert p.changes(GeomorphonParams()) == {"search": 10, "flat": 2.0}
    assert p["search"] == 10
    with pytest.raises(ParameterError, match="unknown geomorphon parameter.*radius"):
        GeomorphonParams.of({"radius": 3})
    with pytest.raises(ParameterError, match="must be a GeomorphonParams or a mapping"):
        GeomorphonParams.of(3)  # type: ignore[arg-type]
