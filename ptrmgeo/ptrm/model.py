"""PTRM models: feature normalization + intercept + coefficients + scale + provenance.

``PTRM = (intercept + sum_c coef_c * G_c) / scale`` where ``G_c`` is the normalized
coverage of class ``c`` (paper names, see :mod:`ptrmgeo.forms`).  A model with
``link="logistic"`` (the project's realism models, :mod:`ptrmgeo.realism`) returns
``sigmoid((intercept + sum_c coef_c * G_c) / scale)`` in [0, 1] instead; ``"identity"``
(the default, and what JSON files without a ``link`` mean) is the formula above.
A model may also ``stack`` further geomorphon settings (e.g. ``[{"search": 10}]``): each
adds the 10 fractions of forms computed at that setting, with features named
``<class>@<label>`` (label e.g. ``search10``, see :func:`setting_label`); fraction
inputs then have ``10 * (1 + len(stack))`` values (primary setting first).
A model may also use the spatial *arrangement* of the forms at some of its settings
(``arrangement``: indices into the settings, 0 = primary): per class the clumping feature
``clump_<class>[@<label>]`` = ``ln((adjacency share + eps) / (fraction + eps))``
(:func:`ptrmgeo.ptrm.adjacency.clumping`, ``eps`` the normalization's).  Its inputs are
then the fractions of every setting followed by the 10 adjacency shares
(``adj_<class>[@<label>]``, :mod:`ptrmgeo.ptrm.adjacency`) of each arrangement setting.

The coefficients mean nothing without the normalization they were fitted with, so a model stores all
four together and round-trips through JSON.

Normalization kinds:

* ``"fraction"`` (alias ``"identity"``): ``G_c`` = coverage fraction in [0, 1].
* ``"minmax"``: ``G_c = (f_c - lo_c) / (hi_c - lo_c)`` with per-class reference
  values; clamped to [0, 1] when ``clip`` is true.
* ``"logratio"``: ``G_c = ln((f_c + eps) / (f_ref + eps))`` for every class except
  the reference class (additive log-ratio; removes the sum-to-one collinearity).
"""

from __future__ import annotations

import functools
import json
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ptrmgeo.errors import InputError, ParameterError, in_file
from ptrmgeo.forms import BY_NAME, PAPER_ORDER
from ptrmgeo.params import GeomorphonParams
from ptrmgeo.ptrm.adjacency import ADJACENCY_PREFIX, CLUMP_PREFIX, clumping
from ptrmgeo.ptrm.defaults import (
    DEFAULT_MODEL,  # noqa: F401  (re-exported: one definition)
    REFERENCE_FILE,
)
from ptrmgeo.ptrm.terrain import NAMES as TERRAIN_NAMES
from ptrmgeo.ptrm.terrain import TerrainSample
from ptrmgeo.ptrm.terrain import col as terrain_col
from ptrmgeo.ptrm.typicality import Stacker, Typicality

log = logging.getLogger(__name__)

FORMAT = "ptrmgeo.PTRMModel"
FORMAT_VERSION = 1
KINDS = ("fraction", "identity", "minmax", "logratio")


def _identity(eta: np.ndarray) -> np.ndarray:
    return eta


def _logistic(eta: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-eta))


#: the model registry: a model is features -> linear predictor -> link; every kind of
#: model differs only by its link. "identity": linear models (the paper's presets, OLS
#: refits of perception scores, :mod:`ptrmgeo.ptrm.fit`); "logistic": probability models
#: (the realism models, :mod:`ptrmgeo.realism.fit`). :func:`register_link` adds more;
#: both fitting paths build their models with :func:`fitted_model`.
LINK_FUNCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "identity": _identity, "logistic": _logistic}
LINKS = tuple(LINK_FUNCTIONS)


def register_link(name: str, function: Callable[[np.ndarray], np.ndarray]) -> None:
    """Register a link (a vectorized function of the linear predictor) under ``name``.

    Examples
    --------
    >>> import numpy as np
    >>> register_link("probit-demo", lambda eta: 0.5 * (1 + np.tanh(eta)))
    >>> "probit-demo" in LINK_FUNCTIONS
    True
    """
    if not name or not callable(function):
        raise ParameterError("register_link needs a name and a callable")
    LINK_FUNCTIONS[str(name)] = function
#: shipped realism models (package data ``ptrmgeo/data/<name>.json``), see ptrmgeo.realism
REALISM_PRESETS = ("realism-v1", "realism-v2", "realism-v3")
#: geomorphon parameters the presets assume (GRASS defaults; the paper states none)
#: (a plain dict, as model files store it)
DEFAULT_GEOMORPHON: dict[str, Any] = GeomorphonParams().to_dict()

FRACTION_PREFIX = "frac_"
FEATURE_PREFIX = "G_"


def setting_label(overrides: dict[str, Any]) -> str:
    """Suffix naming a stacked geomorphon setting: ``{"search": 10}`` -> ``"search10"``."""
    return "".join(f"{k}{v:g}" if isinstance(v, float) else f"{k}{v}"
                   for k, v in sorted(overrides.items()))


def frac_col(name: str) -> str:
    """Column name of a class's coverage fraction in score tables."""
    return FRACTION_PREFIX + name


def feat_col(name: str) -> str:
    """Column name of a class's normalized feature in score tables."""
    return FEATURE_PREFIX + name


@dataclass
class Normalization:
    """How coverage fractions become the model's features."""

    kind: str = "minmax"
    lo: dict[str, float] | None = None  #: minmax: per-class fraction mapped to 0
    hi: dict[str, float] | None = None  #: minmax: per-class fraction mapped to 1
    clip: bool = True  #: minmax: clamp G to [0, 1]
    reference_class: str | None = None  #: logratio: denominator class
    eps: float = 1e-4  #: logratio: added to every fraction
    reference: dict[str, Any] = field(default_factory=dict)  #: where lo/hi come from

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ParameterError(f"normalization kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind == "minmax":
            if not self.lo or not self.hi:
                raise ParameterError("minmax normalization needs per-class 'lo' and 'hi' values")
            for name in PAPER_ORDER:
                if name not in self.lo or name not in self.hi:
                    raise ParameterError(f"minmax normalization lacks lo/hi for class {name!r}")
                if not self.hi[name] > self.lo[name]:
                    raise ParameterError(
                        f"minmax normalization: hi ({self.hi[name]}) must exceed lo "
                        f"({self.lo[name]}) for class {name!r}"
                    )
        if self.kind == "logratio":
            if self.reference_class not in PAPER_ORDER:
                raise ParameterError(
                    f"logratio normalization needs reference_class among {PAPER_ORDER}, "
                    f"got {self.reference_class!r}"
                )
            if not self.eps > 0:
                raise ParameterError("logratio eps must be > 0")

    @property
    def feature_names(self) -> tuple[str, ...]:
        """Classes that have a feature (paper names, paper order)."""
        if self.kind == "logratio":
            return tuple(n for n in PAPER_ORDER if n != self.reference_class)
        return PAPER_ORDER

    def apply(self, frac: np.ndarray) -> np.ndarray:
        """Features from fractions; last axis: 10 classes in paper order -> feature_names."""
        frac = np.asarray(frac, dtype=np.float64)
        if self.kind in ("fraction", "identity"):
            return frac.copy()
        if self.kind == "minmax":
            lo = np.array([self.lo[n] for n in PAPER_ORDER])
            hi = np.array([self.hi[n] for n in PAPER_ORDER])
            g = (frac - lo) / (hi - lo)
            return np.clip(g, 0.0, 1.0) if self.clip else g
        ref = PAPER_ORDER.index(self.reference_class)
        keep = [i for i in range(len(PAPER_ORDER)) if i != ref]
        return np.log((frac[..., keep] + self.eps) / (frac[..., ref : ref + 1] + self.eps))


def _class_name(key: str) -> str | None:
    k = str(key)
    for prefix in (FRACTION_PREFIX, "f_"):
        if k.startswith(prefix):
            k = k[len(prefix) :]
    form = BY_NAME.get(k)
    return form.paper_name if form else None


def fractions_matrix(fractions: Any) -> tuple[np.ndarray, pd.Index | None, bool]:
    """Coerce fractions to an (n, 10) array in paper order.

    Accepts a Series/dict keyed by paper or GRASS names (optionally ``frac_``
    prefixed), a DataFrame with such columns (one row per DEM), a form-histogram
    DataFrame (with a ``fraction`` column) or an array whose last axis has the 10
    classes in paper order.  Returns (matrix, row index or None, single_row).
    """
    if isinstance(fractions, pd.DataFrame) and "fraction" in fractions.columns:
        fractions = fractions["fraction"]
    if isinstance(fractions, dict):
        fractions = pd.Series(fractions, dtype=float)
    if isinstance(fractions, pd.Series):
        mapping = {_class_name(k): float(v) for k, v in fractions.items() if _class_name(k)}
        missing = [n for n in PAPER_ORDER if n not in mapping]
        if missing:
            raise InputError(f"fractions lack classes {missing}")
        return np.array([[mapping[n] for n in PAPER_ORDER]]), None, True
    if isinstance(fractions, pd.DataFrame):
        cols: dict[str, str] = {}
        for c in fractions.columns:
            name = _class_name(c)
            if name and (name not in cols or str(c).startswith(FRACTION_PREFIX)):
                cols[name] = c
        missing = [n for n in PAPER_ORDER if n not in cols]
        if missing:
            raise InputError(
                f"table lacks fraction columns for {missing} (expected e.g. {frac_col(missing[0])})"
            )
        mat = fractions[[cols[n] for n in PAPER_ORDER]].to_numpy(dtype=np.float64)
        return mat, fractions.index, False
    arr = np.asarray(fractions, dtype=np.float64)
    if arr.shape[-1] != len(PAPER_ORDER):
        raise InputError(f"fractions array needs 10 classes on its last axis, got {arr.shape}")
    single = arr.ndim == 1
    return arr.reshape(-1, len(PAPER_ORDER)), None, single


@dataclass
class PTRMModel:
    """A complete PTRM model; see the module docstring for the formula."""

    name: str
    normalization: Normalization
    intercept: float
    coefficients: dict[str, float]  #: per paper class name; a class left out has weight 0
    scale: float = 1.0  #: denominator
    #: geomorphon parameters of the primary setting (a mapping of some of the names is
    #: accepted and completed with GRASS's defaults)
    geomorphon: GeomorphonParams = field(default_factory=GeomorphonParams)
    resolution: float = 200.0  #: metres per cell the model is calibrated at
    provenance: dict[str, Any] = field(default_factory=dict)
    link: str = "identity"  #: "identity" (linear score) or "logistic" (sigmoid, in [0, 1])
    #: further geomorphon settings (overrides of ``geomorphon``) whose fractions are stacked
    stack: list[dict[str, Any]] = field(default_factory=list)
    #: settings (0 = primary, i = ``stack[i - 1]``) whose forms' arrangement is a feature
    arrangement: list[int] = field(default_factory=list)
    #: height-based terrain features (names of :data:`ptrmgeo.ptrm.terrain.NAMES`), inputs
    #: and features ``tf_<name>`` after the geomorphon ones (they need the DEM's heights)
    terrain: list[str] = field(default_factory=list)
    #: how a whole DEM's terrain features come from windows of the training size
    #: (:class:`ptrmgeo.ptrm.terrain.TerrainSample` as a dict); empty: from the whole DEM
    terrain_sample: dict[str, Any] = field(default_factory=dict)
    #: open-set part (realism-v3): ``{"typicality": ..., "stacker": ...}``
    #: (:mod:`ptrmgeo.ptrm.typicality`); the score is then the stacker's P(real)
    open_set: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.link not in LINK_FUNCTIONS:
            raise ParameterError(f"model {self.name!r}: link must be one of "
                                 f"{tuple(LINK_FUNCTIONS)}, got {self.link!r}")
        try:
            self.geomorphon = GeomorphonParams.of(self.geomorphon)
            self.stack = [dict(o) for o in self.stack]
            for o in self.stack:
                if not o:
                    raise ParameterError(f"stacked setting {o!r} must override some of "
                                         f"{', '.join(GeomorphonParams.names())}")
                try:
                    self.geomorphon.replace(**o)  # checks the names and values
                except ParameterError as exc:
                    raise ParameterError(f"stacked setting {o!r}: {exc}") from None
        except ParameterError as exc:
            raise ParameterError(f"model {self.name!r}: {exc}") from None
        try:
            self.arrangement = [int(i) for i in self.arrangement]
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"model {self.name!r}: arrangement must list setting "
                                 f"indices, got {self.arrangement!r}") from exc
        self.terrain = [str(t) for t in self.terrain]
        bad = sorted(set(self.terrain) - set(TERRAIN_NAMES))
        if bad or len(set(self.terrain)) != len(self.terrain):
            raise ParameterError(f"model {self.name!r}: terrain features {self.terrain} must "
                                 f"be distinct names among {list(TERRAIN_NAMES)}")
        try:
            self._sample = (TerrainSample.from_dict(self.terrain_sample)
                            if self.terrain_sample else None)
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(f"model {self.name!r}: terrain_sample {self.terrain_sample!r} "
                                 f"needs window, windows and min_valid ({exc})") from exc
        self._typicality = None
        self._stacker = None
        if self.open_set:
            try:
                self._typicality = Typicality.from_dict(self.open_set["typicality"])
                self._stacker = Stacker.from_dict(self.open_set["stacker"])
            except (KeyError, TypeError, ValueError) as exc:
                raise ParameterError(f"model {self.name!r}: incomplete open_set part "
                                     f"({exc})") from exc
        n_set = 1 + len(self.stack)
        if (len(set(self.arrangement)) != len(self.arrangement)
                or any(not 0 <= i < n_set for i in self.arrangement)):
            raise ParameterError(f"model {self.name!r}: arrangement {self.arrangement} must "
                                 f"name distinct settings among 0..{n_set - 1}")
        names = self.feature_names
        unknown = [k for k in self.coefficients if k not in names]
        if unknown:
            raise ParameterError(
                f"model {self.name!r}: coefficients for {unknown} are not features of its "
                f"{self.normalization.kind} normalization {names}"
            )
        if not (math.isfinite(self.scale) and self.scale != 0):
            raise ParameterError(f"model {self.name!r}: scale must be finite and non-zero")
        self.coefficients = {k: float(v) for k, v in self.coefficients.items()}
        self.intercept = float(self.intercept)
        self.provenance.setdefault("created", datetime.now(UTC).isoformat(timespec="seconds"))

    # -- settings -------------------------------------------------------------------
    @property
    def sample(self) -> TerrainSample | None:
        """How a whole DEM's terrain features are taken (None: from the whole DEM)."""
        return self._sample

    @property
    def labels(self) -> list[str]:
        """Suffix of each geomorphon setting: "" for the primary, then the stacked ones."""
        return ["", *(setting_label(o) for o in self.stack)]

    @property
    def settings(self) -> list[GeomorphonParams]:
        """Full geomorphon parameters of every setting (primary first)."""
        return self.settings_at(self.geomorphon)

    def settings_at(self, primary: GeomorphonParams) -> list[GeomorphonParams]:
        """Every setting with ``primary`` in place of the model's primary one (the stacked
        settings override it as they override the model's)."""
        return [primary, *(primary.replace(**o) for o in self.stack)]

    @property
    def min_side(self) -> int:
        """Smallest DEM side (cells) the model means anything on: its training corpus's
        ``min_side`` (realism models), else 16."""
        corpus = self.provenance.get("corpus")
        return int(corpus.get("min_side", 16)) if isinstance(corpus, dict) else 16

    @property
    def n_fractions(self) -> int:
        """Length of a fraction vector: 10 per setting."""
        return len(PAPER_ORDER) * (1 + len(self.stack))

    @property
    def n_inputs(self) -> int:
        """Length of an input vector: the fractions, then 10 adjacency shares per
        arrangement setting, then the terrain features."""
        return (self.n_fractions + len(PAPER_ORDER) * len(self.arrangement)
                + len(self.terrain))

    @property
    def input_names(self) -> tuple[str, ...]:
        """Keys of the input vector: ``<class>[@<label>]``, then ``adj_<class>[@<label>]``."""
        labels = self.labels
        frac = [n + ("@" + lab if lab else "") for lab in labels for n in PAPER_ORDER]
        adj = [ADJACENCY_PREFIX + n + ("@" + labels[i] if labels[i] else "")
               for i in self.arrangement for n in PAPER_ORDER]
        return tuple(frac + adj + [terrain_col(t) for t in self.terrain])

    @property
    def feature_names(self) -> tuple[str, ...]:
        """Feature names: the normalization's, then ``<name>@<label>`` per stacked setting,
        then ``clump_<class>[@<label>]`` per arrangement setting."""
        base = self.normalization.feature_names
        labels = self.labels
        return (tuple(n + ("@" + lab if lab else "") for lab in labels for n in base)
                + tuple(CLUMP_PREFIX + n + ("@" + labels[i] if labels[i] else "")
                        for i in self.arrangement for n in PAPER_ORDER)
                + tuple(terrain_col(t) for t in self.terrain))

    # -- evaluation -------------------------------------------------------------------
    def _coef_vector(self) -> np.ndarray:
        return np.array([self.coefficients.get(n, 0.0) for n in self.feature_names])

    def _wrong_inputs(self, got: Any) -> InputError:
        adj = (f" and 10 adjacency shares per arrangement setting ({len(self.arrangement)})"
               if self.arrangement else "")
        return InputError(f"model {self.name!r} needs {self.n_inputs} values: 10 fractions "
                          f"per geomorphon setting ({1 + len(self.stack)}){adj}, got {got}")

    def features_array(self, frac: np.ndarray) -> np.ndarray:
        """Normalized features; last axis: 10 fractions (paper order) per setting, then
        10 adjacency shares per arrangement setting (:attr:`input_names`)."""
        frac = np.asarray(frac, dtype=np.float64)
        k = len(PAPER_ORDER)
        if frac.shape[-1] != self.n_inputs:
            raise self._wrong_inputs(frac.shape[-1])
        if not self.stack and not self.arrangement and not self.terrain:
            return self.normalization.apply(frac)
        blocks = [self.normalization.apply(frac[..., i * k:(i + 1) * k])
                  for i in range(1 + len(self.stack))]
        eps = float(self.normalization.eps)
        for j, i in enumerate(self.arrangement):
            adj = frac[..., self.n_fractions + j * k:self.n_fractions + (j + 1) * k]
            blocks.append(clumping(adj, frac[..., i * k:(i + 1) * k], eps))
        if self.terrain:
            blocks.append(frac[..., self.n_inputs - len(self.terrain):])
        return np.concatenate(blocks, axis=-1)

    def score_array(self, frac: np.ndarray) -> np.ndarray:
        """PTRM for inputs whose last axis holds the 10 classes in paper order per setting
        (then the adjacency shares of a model with ``arrangement``, then its terrain
        features).  An open-set model returns its stacker's P(real) of the linear
        predictor and the typicality."""
        if self._stacker is not None:
            return self._stacker(self.linear_predictor(frac), self.log_typicality_array(frac))
        return LINK_FUNCTIONS[self.link](self.linear_predictor(frac))

    def log_typicality_array(self, frac: np.ndarray) -> np.ndarray:
        """``log`` typicality (:class:`ptrmgeo.ptrm.typicality.Typicality`) of inputs
        ``frac``; NaN for a model without an open-set part."""
        if self._typicality is None:
            return np.full(np.shape(frac)[:-1], np.nan)
        g = self.features_array(frac)
        return self._typicality.log_p(g.reshape(-1, g.shape[-1])).reshape(g.shape[:-1])

    def typicality(self, fractions: Any) -> float | pd.Series:
        """Typicality in (0, 1] of one DEM's inputs (float) or of a table's rows (Series);
        NaN for models without an open-set part."""
        mat, index, single = self.fractions_matrix(fractions)
        t = np.exp(self.log_typicality_array(mat))
        return float(t[0]) if single else pd.Series(t, index=index, name="typicality")

    def linear_predictor(self, frac: np.ndarray) -> np.ndarray:
        """``(intercept + G @ coef) / scale`` (the score before the link)."""
        g = self.features_array(frac)
        return (self.intercept + g @ self._coef_vector()) / self.scale

    def fractions_matrix(self, fractions: Any) -> tuple[np.ndarray, pd.Index | None, bool]:
        """:func:`fractions_matrix` for every input of the model (:attr:`input_names`:
        keys ``<class>@<label>`` when stacked, ``adj_<class>[@<label>]`` for arrangement)."""
        if not self.stack and not self.arrangement:
            return fractions_matrix(fractions)
        if isinstance(fractions, dict):
            fractions = pd.Series(fractions, dtype=float)
        if isinstance(fractions, pd.Series | pd.DataFrame):
            series = isinstance(fractions, pd.Series)
            keys = fractions.index if series else fractions.columns
            labels = self.labels
            wanted = [(lab, False) for lab in labels] + [(labels[i], True)
                                                          for i in self.arrangement]
            parts, index, single = [], None, True
            for lab, adj in wanted:
                sel = [k for k in keys if str(k).startswith(ADJACENCY_PREFIX) == adj
                       and (str(k).endswith("@" + lab) if lab else "@" not in str(k))]
                part = fractions[sel] if sel else fractions.iloc[:0]
                cut = len(ADJACENCY_PREFIX) if adj else 0
                ren = {k: str(k)[cut:len(str(k)) - (len(lab) + 1 if lab else 0)] for k in sel}
                part = part.rename(ren) if series else part.rename(columns=ren)
                what = ("adjacency shares" if adj else "fractions") + \
                    f" at setting {lab or 'primary'}"
                try:
                    mat, index, single = fractions_matrix(part)
                except InputError as exc:
                    raise InputError(f"model {self.name!r}, {what}: {exc}") from exc
                parts.append(mat)
            if self.terrain:
                names = [terrain_col(t) for t in self.terrain]
                missing = [n for n in names if n not in keys]
                if missing:
                    raise InputError(f"model {self.name!r} needs the terrain features "
                                     f"{missing} (computed from the DEM's heights)")
                tv = fractions[names]
                parts.append(np.asarray(tv, dtype=np.float64).reshape(-1, len(names)))
            return np.concatenate(parts, axis=-1), index, single
        arr = np.asarray(fractions, dtype=np.float64)
        if arr.shape[-1] != self.n_inputs:
            raise self._wrong_inputs(f"shape {arr.shape}")
        return arr.reshape(-1, self.n_inputs), None, arr.ndim == 1

    def features(self, fractions: Any) -> pd.Series | pd.DataFrame:
        """Normalized G: a Series (``G_<class>``) for one DEM, a DataFrame for a table."""
        mat, index, single = self.fractions_matrix(fractions)
        g = self.features_array(mat)
        names = [feat_col(n) for n in self.feature_names]
        if single:
            return pd.Series(g[0], index=names, name="feature")
        return pd.DataFrame(g, columns=names, index=index)

    def score(self, fractions: Any) -> float | pd.Series:
        """PTRM of one DEM's fractions (float) or of a table's rows (Series)."""
        mat, index, single = self.fractions_matrix(fractions)
        s = self.score_array(mat)
        if single:
            return float(s[0])
        return pd.Series(s, index=index, name="ptrm")

    # -- persistence ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (with a format tag)."""
        d = asdict(self)
        for k in ("terrain", "terrain_sample", "open_set"):  # older files stay byte for byte
            if not d[k]:
                del d[k]
        return {"format": FORMAT, "format_version": FORMAT_VERSION, **d}

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, source: str = "model") -> PTRMModel:
        """Inverse of :meth:`to_dict`; raises InputError naming ``source`` on bad content."""
        if d.get("format") != FORMAT:
            raise InputError(f"{source}: not a ptrmgeo PTRM model (format tag {d.get('format')!r})")
        try:
            norm = Normalization(**d["normalization"])
            return cls(
                name=d["name"],
                normalization=norm,
                intercept=d["intercept"],
                coefficients=d["coefficients"],
                scale=d.get("scale", 1.0),
                geomorphon=d.get("geomorphon", {}),
                resolution=float(d.get("resolution", 200.0)),
                provenance=d.get("provenance", {}),
                link=d.get("link", "identity"),
                stack=d.get("stack", []),
                arrangement=d.get("arrangement", []),
                terrain=d.get("terrain", []),
                terrain_sample=d.get("terrain_sample", {}),
                open_set=d.get("open_set", {}),
            )
        except (KeyError, TypeError) as exc:
            raise InputError(f"{source}: incomplete PTRM model ({exc})") from exc
        except ParameterError as exc:
            raise InputError(f"{source}: {exc}") from exc

    def to_json(self, path: str | Path) -> Path:
        """Write the model as JSON; returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=2, sort_keys=False) + "\n")
        return path

    @classmethod
    def from_json(cls, path: str | Path) -> PTRMModel:
        """Read a model written by :meth:`to_json`."""
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError as exc:
            raise in_file(path, "model file not found") from exc
        except (OSError, json.JSONDecodeError) as exc:
            raise in_file(path, f"cannot read model JSON ({exc})") from exc
        return cls.from_dict(d, source=str(path))

    # -- presets ----------------------------------------------------------------------
    @classmethod
    def preset(
        cls, name: str, *, reference: dict[str, Any] | str | Path | None = None
    ) -> PTRMModel:
        """The paper's equations with the frozen min-max reference of this package.

        ``"paper-eq1"`` (fit on all 599 images) or ``"paper-eq2"`` (mean of five 80/20
        refits).  ``reference`` swaps in another reference (a dict as written by
        :func:`ptrmgeo.ptrm.reference.build_reference` or the path to its JSON).
        """
        spec = PAPER_EQUATIONS.get(name)
        if spec is None:
            raise ParameterError(
                f"unknown PTRM preset {name!r}; choose one of {list(PAPER_EQUATIONS)}"
            )
        if spec.get("normalization") == "fraction":
            return _raw_preset(cls, name, spec, reference)
        ref = load_reference(reference)
        norm = Normalization(
            kind="minmax",
            lo=dict(ref["lo"]),
            hi=dict(ref["hi"]),
            clip=True,
            reference={k: ref[k] for k in ("name", "description", "recipe", "created") if k in ref},
        )
        return cls(
            name=name,
            normalization=norm,
            intercept=spec["intercept"],
            coefficients=dict(spec["coefficients"]),
            scale=spec["scale"],
            geomorphon=ref.get("recipe", {}).get("geomorphon", {}),
            resolution=float(ref.get("recipe", {}).get("target_res", 200.0)),
            provenance={
                "source": spec["source"],
                "reference_corpus": ref.get("description", ""),
                "note": spec["note"],
                "created": ref.get("created", ""),
            },
        )

    @classmethod
    def load(cls, spec: PTRMModel | str | Path) -> PTRMModel:
        """A model from a preset name, a JSON path, or a model (returned as is)."""
        if isinstance(spec, PTRMModel):
            return spec
        if str(spec) in PAPER_EQUATIONS:
            return cls.preset(str(spec))
        if str(spec) in REALISM_PRESETS:
            return cls.packaged(str(spec))
        path = Path(spec)
        if path.suffix.lower() == ".json" or path.exists():
            return cls.from_json(path)
        raise ParameterError(
            f"model must be one of {[*PAPER_EQUATIONS, *REALISM_PRESETS]} or a model .json "
            f"file, got {spec!r}"
        )

    @classmethod
    def packaged(cls, name: str) -> PTRMModel:
        """A model shipped as package data ``ptrmgeo/data/<name>.json`` (e.g. realism-v1)."""
        if name not in REALISM_PRESETS:
            raise ParameterError(f"unknown packaged model {name!r}; choose one of "
                                 f"{list(REALISM_PRESETS)}")
        return cls.from_dict(_packaged_dict(name), source=f"package data {name}.json")


@functools.cache
def _parsed(name: str) -> dict[str, Any]:
    """A packaged model's JSON, read and parsed once per process (a realism-v3 file is 2 MB
    and parsing it cost more than scoring a DEM; ``score`` loads the model per DEM)."""
    src = f"package data {name}.json"
    try:
        text = resources.files("ptrmgeo").joinpath("data", f"{name}.json").read_text()
    except (FileNotFoundError, ModuleNotFoundError) as exc:
        raise InputError(f"{src} is missing; rebuild it with 'ptrmgeo realism train "
                         f"--out ptrmgeo/data/{name}.json'") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{src}: cannot read model JSON ({exc})") from exc


def _packaged_dict(name: str) -> dict[str, Any]:
    """A packaged model's dict: parsed once; the large read-only parts (provenance, the
    open-set reference) are shared between the models made from it, the rest copied."""
    d = _parsed(name)
    return {**d, "coefficients": dict(d["coefficients"]),
            "provenance": dict(d.get("provenance", {}))}


def fitted_model(*, name: str, link: str, normalization: Normalization, intercept: float,
                 coef: Sequence[float], provenance: dict[str, Any],
                 geomorphon: GeomorphonParams | dict[str, Any] | None = None,
                 resolution: float = 200.0,
                 stack: Sequence[dict[str, Any]] = (), arrangement: Sequence[int] = (),
                 names: Sequence[str] | None = None, terrain: Sequence[str] = ()
                 ) -> PTRMModel:
    """A fitted model of any registered ``link`` (scale 1) from its coefficient vector.

    ``coef`` follows ``names`` (default: the model's :attr:`PTRMModel.feature_names`,
    i.e. the normalization's features, then those of each ``stack`` setting, then the
    clumping features of each ``arrangement`` setting); a name
    left out has weight 0.  The one constructor of :mod:`ptrmgeo.ptrm.fit` (OLS, identity
    link) and :mod:`ptrmgeo.realism.fit` (logistic link).
    """
    model = PTRMModel(name=name, normalization=normalization, intercept=float(intercept),
                      coefficients={}, scale=1.0,
                      geomorphon=geomorphon or {},
                      resolution=float(resolution), provenance=provenance, link=link,
                      stack=list(stack), arrangement=list(arrangement),
                      terrain=list(terrain))
    names = list(model.feature_names if names is None else names)
    if len(names) != len(coef):
        raise ParameterError(f"model {name!r}: {len(coef)} coefficients for {len(names)} "
                             "features")
    unknown = [n for n in names if n not in model.feature_names]
    if unknown:
        raise ParameterError(f"model {name!r}: {unknown} are not features of it")
    model.coefficients = {n: float(c) for n, c in zip(names, coef, strict=True)}
    return model


def load_reference(reference: dict[str, Any] | str | Path | None = None) -> dict[str, Any]:
    """The presets' min-max reference: the packaged one (None), a dict, or a JSON file."""
    if isinstance(reference, dict):
        ref = reference
        src = "reference dict"
    elif reference is None:
        src = f"package data {REFERENCE_FILE}"
        try:
            text = resources.files("ptrmgeo").joinpath("data", REFERENCE_FILE).read_text()
        except (FileNotFoundError, ModuleNotFoundError) as exc:
            raise InputError(
                f"{src} is missing; rebuild it with 'ptrmgeo ptrm-reference' "
                "(python -m ptrmgeo.ptrm.reference)"
            ) from exc
        ref = json.loads(text)
    else:
        src = str(reference)
        try:
            ref = json.loads(Path(reference).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise in_file(reference, f"cannot read reference JSON ({exc})") from exc
    for key in ("lo", "hi"):
        if not isinstance(ref.get(key), dict):
            raise InputError(f"{src}: reference lacks per-class {key!r} values")
    return ref


_PAPER_NOTE = (
    "Coefficients as printed in Rajasekaran et al., PTRM (arXiv 1909.04610). The paper's "
    "per-class normalization ranges were never published; G here is min-max normalized "
    "with this package's frozen reference corpus, so scores are NOT the paper's numbers "
    "(see docs/ptrm.md). The printed denominators appear swapped between eq. 1 and eq. 2; "
    "they are kept as printed."
)

PAPER_EQUATIONS: dict[str, dict[str, Any]] = {
    "paper-eq1": {
        "intercept": -38.02,
        "coefficients": {
            "depression": 3.55, "summit": 1.75, "flat": 25.12, "valley": 9.61, "ridge": 7.59,
            "hollow": 6.71, "spur": 9.02, "shoulder": 7.31, "slope": 28.95, "footslope": 7.63,
        },
        "scale": 69.96,
        "source": "Rajasekaran et al. 2019, eq. 1 (OLS on all 599 images)",
        "note": _PAPER_NOTE,
    },
    "paper-eq2": {
        "intercept": -38.44,
        "coefficients": {
            "depression": 3.61, "summit": 1.77, "flat": 25.40, "valley": 9.71, "ridge": 7.65,
            "hollow": 6.77, "spur": 9.14, "shoulder": 7.40, "slope": 29.26, "footslope": 7.69,
        },
        "scale": 69.22,
        "source": "Rajasekaran et al. 2019, eq. 2 (mean of five 80/20 cross-validation fits)",
        "note": _PAPER_NOTE,
    },
}
#: rgeomorphon 0.4's convention (``geomorphon_ptrm``): eq. 1 on the raw class fractions
PAPER_EQUATIONS["paper-eq1-raw"] = {
    **PAPER_EQUATIONS["paper-eq1"],
    "normalization": "fraction",
    "source": "Rajasekaran et al. 2019, eq. 1, on raw coverage fractions (no normalization), "
              "as rgeomorphon 0.4 computes PTRM",
    "note": ("Eq. 1 as printed with G = the plain coverage fraction of each class (sum 1), "
             "rgeomorphon 0.4's convention: scores are negative for any distribution "
             "(at most (-38.02 + 28.95) / 69.96 = -0.13, all slope); not the paper's scale "
             "(see docs/ptrm.md). rgeomorphon also classifies the outer ring of cells: "
             "ptrm(..., edges='pad')."),
}


def _raw_preset(cls: type[PTRMModel], name: str, spec: dict[str, Any],
                reference: Any) -> PTRMModel:
    """A paper equation on raw fractions (no reference: there is nothing to normalize by)."""
    if reference is not None:
        raise ParameterError(f"preset {name!r} uses raw fractions; it takes no reference")
    return cls(name=name, normalization=Normalization(kind="fraction"),
               intercept=spec["intercept"], coefficients=dict(spec["coefficients"]),
               scale=spec["scale"], geomorphon={}, resolution=200.0,
               provenance={"source": spec["source"], "note": spec["note"]})
