"""Typicality: how far a DEM's features lie from real terrain, as a calibrated p-value.

A discriminator trained on real against fake terrain says which side of its boundary a DEM
falls on; it says nothing about a DEM unlike *both*.  Typicality measures the distance to
real terrain alone: the distance ``d`` from a feature vector to its ``k``-th nearest real
training window (features standardized by the real windows' mean and spread), turned into
the share of real windows that lie at least as far from the *other regions'* windows::

    t(d) = (1 + #{c_i >= d}) / (n + 1)

where ``c_i`` is the ``k``-th-neighbour distance of real window ``i`` to the windows of
every other region group (a held-out calibration: a real DEM from a region never seen
is as typical as the training regions are of each other, so ``t`` of unseen real terrain
is about uniform on (0, 1]).  Beyond the largest ``c_i`` the p-value keeps falling, with
an exponential tail whose scale is the spread of the largest 10 % of ``c_i``, so that
terrain far outside every real window keeps getting less typical.

Example
-------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> ref = rng.normal(size=(400, 3))
>>> typ = Typicality.fit(ref, groups=np.arange(400) % 8, k=5)
>>> t = typ(np.array([[0.0, 0.0, 0.0], [8.0, 8.0, 8.0]]))
>>> bool(t[0] > 0.5), bool(t[1] < 1e-3)
(True, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ptrmgeo.errors import ParameterError

#: neighbours: the distance to the k-th nearest real window
DEFAULT_K = 5
#: log typicality is clipped here (an exponential tail would go on for ever)
LOG_FLOOR = -50.0


def _kth_distance(q: np.ndarray, ref: np.ndarray, k: int,
                  exclude: np.ndarray | None = None) -> np.ndarray:
    """Distance of each row of ``q`` to its ``k``-th nearest row of ``ref`` (rows of
    ``exclude`` (len(q), len(ref)) True are not neighbours)."""
    out = np.empty(len(q))
    for s in range(0, len(q), 512):
        d2 = (np.sum(q[s:s + 512] ** 2, axis=1)[:, None] + np.sum(ref**2, axis=1)[None, :]
              - 2.0 * q[s:s + 512] @ ref.T)
        d2 = np.maximum(d2, 0.0)
        if exclude is not None:
            d2 = np.where(exclude[s:s + 512], np.inf, d2)
        kk = min(k, d2.shape[1]) - 1
        out[s:s + 512] = np.sqrt(np.partition(d2, kk, axis=1)[:, kk])
    return out


@dataclass
class Typicality:
    """A fitted typicality measure (module docstring); JSON round trip via
    :meth:`to_dict` / :meth:`from_dict`."""

    center: np.ndarray  #: (m,) feature means of the real windows
    spread: np.ndarray  #: (m,) feature standard deviations of the real windows
    reference: np.ndarray  #: (n, m) standardized real windows
    calibration: np.ndarray  #: (n,) sorted leave-region-out k-th-neighbour distances
    k: int = DEFAULT_K
    tail: float = 1.0  #: scale of the exponential tail beyond the largest calibration distance

    @classmethod
    def fit(cls, g: np.ndarray, groups: Any, *, k: int = DEFAULT_K) -> Typicality:
        """Fit on real windows ``g`` (n, m) whose region groups are ``groups`` (n,)."""
        g = np.asarray(g, dtype=float)
        groups = np.asarray(groups)
        if g.ndim != 2 or len(g) != len(groups) or len(set(groups.tolist())) < 2:
            raise ParameterError("typicality needs (n, m) real windows from at least two "
                                 "region groups")
        center = g.mean(axis=0)
        spread = g.std(axis=0)
        spread[spread == 0] = 1.0
        ref = (g - center) / spread
        same = groups[:, None] == groups[None, :]
        cal = np.sort(_kth_distance(ref, ref, k, exclude=same))
        top = cal[int(0.9 * len(cal)):]
        tail = float(max(top.std(), 1e-3 * max(cal[-1], 1e-9)))
        return cls(center=center, spread=spread, reference=ref, calibration=cal, k=int(k),
                   tail=tail)

    def distance(self, g: np.ndarray) -> np.ndarray:
        """k-th-nearest-real-window distance of feature rows ``g`` (n, m)."""
        q = (np.atleast_2d(np.asarray(g, dtype=float)) - self.center) / self.spread
        return _kth_distance(q, self.reference, self.k)

    def log_p(self, g: np.ndarray) -> np.ndarray:
        """``log t`` of feature rows ``g`` (clipped at :data:`LOG_FLOOR`)."""
        d = self.distance(g)
        n = len(self.calibration)
        beyond = n - np.searchsorted(self.calibration, d, side="left")
        logt = np.log((1.0 + beyond) / (n + 1.0))
        over = d > self.calibration[-1]
        logt[over] -= (d[over] - self.calibration[-1]) / self.tail
        return np.maximum(logt, LOG_FLOOR)

    def __call__(self, g: np.ndarray) -> np.ndarray:
        """Typicality ``t`` in (0, 1] of feature rows ``g`` (n, m)."""
        return np.exp(self.log_p(g))

    def to_dict(self, digits: int = 4) -> dict[str, Any]:
        """JSON-able record (rounded to ``digits`` decimals)."""
        r = lambda a: np.round(np.asarray(a, dtype=float), digits).tolist()  # noqa: E731
        return {"k": self.k, "tail": round(self.tail, 6), "center": r(self.center),
                "spread": r(self.spread), "calibration": r(self.calibration),
                "reference": r(self.reference)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Typicality:
        """Inverse of :meth:`to_dict`."""
        return cls(center=np.asarray(d["center"], float), spread=np.asarray(d["spread"], float),
                   reference=np.asarray(d["reference"], float),
                   calibration=np.asarray(d["calibration"], float), k=int(d["k"]),
                   tail=float(d["tail"]))


#: the stacker's inputs
STACK_INPUTS = ("eta", "log_t")


def sigmoid(x: np.ndarray) -> np.ndarray:
    """1 / (1 + exp(-x)), without overflow warnings."""
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-np.asarray(x, dtype=float)))


#: the stacker's forms: ``gate`` (c = 0) and ``tempered`` (c fitted)
STACK_FORMS = ("gate", "tempered")


@dataclass
class Stacker:
    """How a discriminator's linear predictor ``eta`` and the typicality ``t`` combine::

        P(real) = sigmoid(a0 + a1 * t**c * eta) * sigmoid(b0 + b1 * log t)

    a *gate*: terrain unlike every real window (``log t`` very low) is fake whatever the
    discriminator says, and where the terrain is typical the discriminator decides.  With
    ``c > 0`` (the *tempered* form) the discriminator's evidence is weighed by how typical
    the terrain is: on terrain as typical as real windows (``t`` near 1) it counts fully,
    on terrain less typical it is shrunk towards the prior ``sigmoid(a0)`` (the
    discriminator was not trained on anything like it), and the gate decides the rest.
    ``P`` increases with ``eta`` for every ``t``.  ``c = 0`` is the plain gate.  Fitted by
    weighted maximum likelihood on *held-out* values (:mod:`ptrmgeo.realism.open_set`);
    ``eta`` is clipped to [-30, 30].

    Examples
    --------
    >>> st = Stacker(a0=0.0, a1=1.0, b0=10.0, b1=2.0)
    >>> p = st(np.array([6.0, 6.0, -6.0]), np.array([-0.5, -12.0, -0.5]))
    >>> [round(float(v), 3) for v in p]
    [0.997, 0.0, 0.002]
    >>> tempered = Stacker(a0=0.0, a1=1.0, b0=10.0, b1=2.0, c=1.0)
    >>> [round(float(v), 3) for v in tempered(np.array([-6.0, -6.0]), np.log([1.0, 0.05]))]
    [0.002, 0.418]
    """

    a0: float
    a1: float
    b0: float
    b1: float
    c: float = 0.0

    @classmethod
    def fit(cls, eta: np.ndarray, log_t: np.ndarray, y: np.ndarray, w: np.ndarray, *,
            form: str = "gate") -> Stacker:
        """Weighted maximum likelihood of ``y`` (1 real, 0 fake), deterministic; ``form``
        one of :data:`STACK_FORMS` (``c`` fitted, at least 0, or fixed at 0)."""
        from scipy.optimize import minimize

        if form not in STACK_FORMS:
            raise ParameterError(f"stacker form must be one of {STACK_FORMS}, got {form!r}")
        e = np.clip(np.asarray(eta, float), -30, 30)
        lt = np.asarray(log_t, float)
        y = np.asarray(y, float)
        w = np.asarray(w, float) / np.sum(w)

        def nll(th: np.ndarray) -> float:
            c = abs(th[4]) if len(th) > 4 else 0.0
            p = np.clip(sigmoid(th[0] + th[1] * np.exp(c * lt) * e)
                        * sigmoid(th[2] + th[3] * lt), 1e-12, 1 - 1e-12)
            return -float(np.sum(w * (y * np.log(p) + (1 - y) * np.log(1 - p))))

        x0 = [0.0, 1.0, 3.0, 1.0] + ([0.0] if form == "tempered" else [])
        r = minimize(nll, np.array(x0), method="Nelder-Mead",
                     options={"maxiter": 8000 * (len(x0) - 3), "xatol": 1e-7, "fatol": 1e-10})
        a0, a1, b0, b1 = (float(v) for v in r.x[:4])
        return cls(a0=a0, a1=a1, b0=b0, b1=b1, c=abs(float(r.x[4])) if form == "tempered"
                   else 0.0)

    @property
    def form(self) -> str:
        """``gate`` (c = 0) or ``tempered``."""
        return "tempered" if self.c else "gate"

    def __call__(self, eta: np.ndarray, log_t: np.ndarray) -> np.ndarray:
        """P(real)."""
        e = np.clip(np.asarray(eta, float), -30, 30)
        lt = np.asarray(log_t, float)
        return (sigmoid(self.a0 + self.a1 * np.exp(self.c * lt) * e)
                * sigmoid(self.b0 + self.b1 * lt))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able record (a plain gate's record has no ``c``, as before)."""
        d = {"a0": round(self.a0, 6), "a1": round(self.a1, 6), "b0": round(self.b0, 6),
             "b1": round(self.b1, 6), "inputs": list(STACK_INPUTS),
             "form": "sigmoid(a0 + a1 * eta) * sigmoid(b0 + b1 * log t)"}
        if self.c:
            d["c"] = round(self.c, 6)
            d["form"] = "sigmoid(a0 + a1 * t**c * eta) * sigmoid(b0 + b1 * log t)"
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Stacker:
        """Inverse of :meth:`to_dict`."""
        return cls(a0=float(d["a0"]), a1=float(d["a1"]), b0=float(d["b0"]),
                   b1=float(d["b1"]), c=float(d.get("c", 0.0)))
