"""Reward-uncertainty sets over named reward terms: hull, box and ball of weightings.

The env reports, every step, a vector of named reward *terms* ``t``; an agent's
reward is a weighting ``w . t``, and its uncertainty set is a set of weightings
``W`` around a nominal one:

* :class:`HullWeightSet`: the convex hull of K candidate weightings (for
  example the customised rewards of K arenas);
* :class:`BoxWeightSet`: per-term intervals ``nominal +- radius``;
* :class:`BallWeightSet`: an L2 ball ``||(w - nominal) / scale|| <= radius``
  (an ellipsoid when the per-term scales differ; scale 0 pins a term).

Every set gives the exact worst case ``min_{w in W} w . t`` of a term vector
and a differentiable map from an unconstrained vector to a point of the set,
so a nature network (:mod:`robust_marl.robust.nature`) can never leave it.
"""

from __future__ import annotations

import itertools
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from robust_marl.errors import ConfigError

if TYPE_CHECKING:
    import torch

# torch and scipy load on first use: a config check builds weight sets (to validate
# them) and must not pay for either.

FloatArray = NDArray[np.float64]

#: Most box corners :meth:`BoxWeightSet.points` lists (2 ** terms with a radius).
MAX_CORNERS = 64


# ---------------------------------------------------------------- helpers
def weight_vector(
    weights: Mapping[str, float], term_names: Sequence[str], what: str = "weights"
) -> FloatArray:
    """A term-weight table as a vector in ``term_names`` order (missing terms weigh 0)."""
    unknown = sorted(set(weights) - set(term_names))
    if unknown:
        raise ConfigError(f"{what}: unknown reward term(s) {unknown}; terms are {list(term_names)}")
    vec = np.array([float(weights.get(k, 0.0)) for k in term_names], dtype=np.float64)
    if not np.all(np.isfinite(vec)):
        raise ConfigError(f"{what}: weights must be finite, got {dict(weights)}")
    return vec


def weighted_sum(weights: torch.Tensor, terms: torch.Tensor) -> torch.Tensor:
    """``sum_k w_k t_k`` over the last axis, accumulated left to right from 0.

    The order matches ``sum(w[k] * t[k] for k in names)`` in Python, so in
    float64 the result equals an env's own weighted sum bit for bit.
    """
    import torch

    shape = torch.broadcast_shapes(weights.shape, terms.shape)[:-1]
    acc = torch.zeros(shape, dtype=terms.dtype, device=terms.device)
    for k in range(terms.shape[-1]):
        acc = acc + weights[..., k] * terms[..., k]
    return acc


def check_term_names(term_names: Sequence[str]) -> tuple[str, ...]:
    """The term names as a tuple of strings; empty or repeated names raise one line."""
    names = tuple(str(n) for n in term_names)
    if not names:
        raise ConfigError("term_names is empty: name the reward terms the weights apply to")
    if len(set(names)) != len(names):
        raise ConfigError(f"term_names has duplicates: {list(names)}")
    return names


# ---------------------------------------------------------------- sets
class WeightSet(ABC):
    """A compact convex set of term weightings ``w`` (vectors over ``term_names``).

    ``nominal`` is the weighting the env rewards with. ``param_dim`` is the
    width of the unconstrained vector :meth:`weights_from_raw` maps into the set.
    """

    term_names: tuple[str, ...]
    nominal: FloatArray

    @property
    def dim(self) -> int:
        """Number of reward terms (the length of a weighting)."""
        return len(self.term_names)

    @property
    @abstractmethod
    def param_dim(self) -> int:
        """Width of a nature network's raw output."""

    @property
    @abstractmethod
    def is_singleton(self) -> bool:
        """True if the set holds one weighting only."""

    @abstractmethod
    def weights_from_raw(self, raw: torch.Tensor) -> torch.Tensor:
        """``(..., param_dim)`` unconstrained -> ``(..., dim)`` float64 points of the set."""

    @abstractmethod
    def worst_case(self, terms: ArrayLikeF) -> tuple[FloatArray, FloatArray]:
        """Exact ``argmin_w w . t`` and ``min_w w . t`` for term vectors ``(..., dim)``."""

    @abstractmethod
    def contains(self, w: ArrayLikeF, atol: float = 1e-9) -> bool:
        """Whether the weighting ``w`` (shape ``(dim,)``) lies in the set."""

    @abstractmethod
    def points(self) -> dict[str, FloatArray]:
        """Named extreme points for evaluation (hull vertices, box corners; none for a ball)."""

    def point_count(self) -> int:
        """How many points :meth:`points` names (a box counts its corners, never lists them)."""
        return len(self.points())

    def worst_value(self, terms: ArrayLikeF) -> FloatArray:
        """``min_w w . t`` for term vectors ``(..., dim)``."""
        return self.worst_case(terms)[1]

    def _terms(self, terms: ArrayLikeF) -> FloatArray:
        t = np.asarray(terms, dtype=np.float64)
        if t.shape[-1:] != (self.dim,):
            raise ConfigError(f"term vectors need last axis {self.dim}, got shape {t.shape}")
        return t


ArrayLikeF = FloatArray | Sequence[float] | Sequence[Sequence[float]]


class HullWeightSet(WeightSet):
    """Convex hull of K weightings (rows of ``vertices``), named ``vertex_names``.

    Parameterisation: ``w = softmax(z) @ vertices`` with ``z`` of width K.
    """

    def __init__(
        self,
        term_names: Sequence[str],
        vertices: ArrayLikeF,
        nominal: ArrayLikeF | None = None,
        vertex_names: Sequence[str] | None = None,
    ) -> None:
        self.term_names = check_term_names(term_names)
        v = np.asarray(vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[0] < 1 or v.shape[1] != self.dim:
            raise ConfigError(
                f"hull vertices need shape (K >= 1, {self.dim}), got {np.shape(vertices)}"
            )
        if not np.all(np.isfinite(v)):
            raise ConfigError("hull vertices must be finite")
        self.vertices = v
        names = list(vertex_names) if vertex_names is not None else [f"v{k}" for k in range(len(v))]
        if len(names) != len(v) or len(set(names)) != len(names):
            raise ConfigError(f"need {len(v)} distinct vertex names, got {names}")
        self.vertex_names = tuple(str(n) for n in names)
        self.nominal = (
            v.mean(axis=0) if nominal is None else np.asarray(nominal, np.float64).reshape(self.dim)
        )

    @cached_property
    def vertices_t(self) -> torch.Tensor:
        """The vertices as a float64 tensor (built on first use)."""
        import torch

        return torch.from_numpy(self.vertices.copy())

    @property
    def param_dim(self) -> int:
        """K, one softmax logit per vertex."""
        return int(self.vertices.shape[0])

    @property
    def is_singleton(self) -> bool:
        """True when every vertex is the same weighting."""
        return bool(np.all(self.vertices == self.vertices[0]))

    def weights_from_raw(self, raw: torch.Tensor) -> torch.Tensor:
        """``softmax(z) @ vertices``: a convex combination, so always inside the hull."""
        import torch

        return torch.softmax(raw.double(), dim=-1) @ self.vertices_t.to(raw.device)

    def worst_case(self, terms: ArrayLikeF) -> tuple[FloatArray, FloatArray]:
        """A linear objective is smallest at a vertex: the least of the K vertex values."""
        t = self._terms(terms)
        values = t @ self.vertices.T  # (..., K)
        k = np.argmin(values, axis=-1)
        return self.vertices[k], np.take_along_axis(values, k[..., None], -1)[..., 0]

    def soft_worst_case(
        self, terms: ArrayLikeF, temperature: float
    ) -> tuple[FloatArray, FloatArray]:
        """The entropy-regularised worst case: vertex weights ``p = softmax(-v / tau)`` of
        the vertex values ``v = vertices . t``, the weighting ``p @ vertices`` and the
        value it charges, ``p . v``.

        ``p`` minimises ``p . v + tau * sum(p log p)`` over the simplex, so it is a point
        of the hull that charges at most ``tau * log(K)`` more than :meth:`worst_case`,
        and it tends to the worst vertex as ``tau -> 0`` (to the centroid as ``tau ->
        inf``). Unlike the exact worst case it moves smoothly with ``t``: where two
        vertices nearly tie it mixes them instead of jumping from one to the other.
        """
        if not temperature > 0:
            raise ConfigError(f"soft worst case: temperature must be > 0, got {temperature}")
        values = self._terms(terms) @ self.vertices.T  # (..., K)
        z = -(values - values.min(axis=-1, keepdims=True)) / temperature  # max 0: no overflow
        p = np.exp(z)
        p /= p.sum(axis=-1, keepdims=True)
        return p @ self.vertices, np.sum(p * values, axis=-1)

    def contains(self, w: ArrayLikeF, atol: float = 1e-9) -> bool:
        # Feasibility LP: lambda >= 0, sum lambda = 1, vertices^T lambda = w (within atol).
        """Whether ``w`` is a convex combination of the vertices (feasibility LP, ``atol``)."""
        x = np.asarray(w, np.float64).reshape(self.dim)
        k = self.vertices.shape[0]
        a_ub = np.vstack([self.vertices.T, -self.vertices.T])
        b_ub = np.r_[x + atol, -(x - atol)]
        from scipy.optimize import linprog

        res = linprog(
            np.zeros(k), A_ub=a_ub, b_ub=b_ub, A_eq=np.ones((1, k)), b_eq=[1.0],
            bounds=[(0, None)] * k, method="highs",
        )  # fmt: skip
        return bool(res.status == 0)

    def points(self) -> dict[str, FloatArray]:
        """The vertices, by name."""
        return {n: self.vertices[k].copy() for k, n in enumerate(self.vertex_names)}


class BoxWeightSet(WeightSet):
    """Per-term intervals ``nominal - radii <= w <= nominal + radii``.

    Parameterisation: ``w = nominal + radii * tanh(z)``, ``z`` of width ``dim``.
    """

    def __init__(self, term_names: Sequence[str], nominal: ArrayLikeF, radii: ArrayLikeF) -> None:
        self.term_names = check_term_names(term_names)
        self.nominal = np.asarray(nominal, np.float64).reshape(self.dim)
        r = np.broadcast_to(np.asarray(radii, np.float64), (self.dim,)).copy()
        if not np.all(np.isfinite(r)) or np.any(r < 0):
            raise ConfigError(f"box radii must be finite and >= 0, got {r.tolist()}")
        self.radii = r

    @cached_property
    def _nominal_radii_t(self) -> tuple[torch.Tensor, torch.Tensor]:
        import torch

        return torch.from_numpy(self.nominal.copy()), torch.from_numpy(self.radii.copy())

    @property
    def param_dim(self) -> int:
        """One raw value per term."""
        return self.dim

    @property
    def is_singleton(self) -> bool:
        """True when every radius is 0."""
        return bool(np.all(self.radii == 0))

    def weights_from_raw(self, raw: torch.Tensor) -> torch.Tensor:
        """``nominal + radii * tanh(z)``: each term stays in its interval."""
        import torch

        nominal, radii = (t.to(raw.device) for t in self._nominal_radii_t)
        return nominal + radii * torch.tanh(raw.double())

    def worst_case(self, terms: ArrayLikeF) -> tuple[FloatArray, FloatArray]:
        """Each term on its own: ``w_k = nominal_k - radius_k * sign(t_k)``."""
        t = self._terms(terms)
        w = self.nominal - self.radii * np.sign(t)
        return w, t @ self.nominal - np.abs(t) @ self.radii

    def contains(self, w: ArrayLikeF, atol: float = 1e-9) -> bool:
        """Whether every term of ``w`` lies in its interval (within ``atol``)."""
        x = np.asarray(w, np.float64).reshape(self.dim)
        return bool(np.all(np.abs(x - self.nominal) <= self.radii + atol))

    def point_count(self) -> int:
        return 2 ** int(np.count_nonzero(self.radii > 0))

    def points(self) -> dict[str, FloatArray]:
        """The corners over the terms with a non-zero radius (at most :data:`MAX_CORNERS`)."""
        free = [k for k in range(self.dim) if self.radii[k] > 0]
        if 2 ** len(free) > MAX_CORNERS:
            raise ConfigError(
                f"box has 2**{len(free)} corners, more than {MAX_CORNERS}; "
                "its worst fixed weighting is exact without them (worst_value)"
            )
        out: dict[str, FloatArray] = {}
        for signs in itertools.product((-1.0, 1.0), repeat=len(free)):
            w = self.nominal.copy()
            name = []
            for k, s in zip(free, signs, strict=True):
                w[k] += s * self.radii[k]
                name.append(f"{self.term_names[k]}{'+' if s > 0 else '-'}")
            out[",".join(name) or "nominal"] = w
        return out


class BallWeightSet(WeightSet):
    """``||(w - nominal) / scales||_2 <= radius``; a term with scale 0 is pinned.

    Parameterisation: ``w = nominal + radius * scales * z / max(1, ||z||)``
    (``z`` projected onto the unit ball, then scaled), ``z`` of width ``dim``.
    """

    def __init__(
        self,
        term_names: Sequence[str],
        nominal: ArrayLikeF,
        radius: float,
        scales: ArrayLikeF | None = None,
    ) -> None:
        self.term_names = check_term_names(term_names)
        self.nominal = np.asarray(nominal, np.float64).reshape(self.dim)
        if not (math.isfinite(float(radius)) and float(radius) >= 0):
            raise ConfigError(f"ball radius must be finite and >= 0, got {radius}")
        self.radius = float(radius)
        s = np.ones(self.dim) if scales is None else np.asarray(scales, np.float64)
        s = np.broadcast_to(s, (self.dim,)).copy()
        if not np.all(np.isfinite(s)) or np.any(s < 0):
            raise ConfigError(f"ball scales must be finite and >= 0, got {s.tolist()}")
        self.scales = s

    @cached_property
    def _nominal_step_t(self) -> tuple[torch.Tensor, torch.Tensor]:
        import torch

        return torch.from_numpy(self.nominal.copy()), torch.from_numpy(self.radius * self.scales)

    @property
    def param_dim(self) -> int:
        """One raw value per term."""
        return self.dim

    @property
    def is_singleton(self) -> bool:
        """True when the radius is 0 or every term is pinned (scale 0)."""
        return self.radius == 0 or bool(np.all(self.scales == 0))

    def weights_from_raw(self, raw: torch.Tensor) -> torch.Tensor:
        """``nominal + radius * scales * z / max(1, ||z||)``: z clipped to the unit ball."""
        import torch

        nominal, step = (t.to(raw.device) for t in self._nominal_step_t)
        z = raw.double()
        norm = torch.linalg.vector_norm(z, dim=-1, keepdim=True)
        return nominal + step * (z / torch.clamp(norm, min=1.0))

    def worst_case(self, terms: ArrayLikeF) -> tuple[FloatArray, FloatArray]:
        """Step ``radius`` against the scaled terms: ``t . nominal - radius * ||scales * t||``."""
        t = self._terms(terms)
        st = t * self.scales
        norm = np.linalg.norm(st, axis=-1, keepdims=True)
        safe = np.where(norm > 0, norm, 1.0)
        w = self.nominal - self.radius * self.scales * st / safe
        return w, t @ self.nominal - self.radius * norm[..., 0]

    def contains(self, w: ArrayLikeF, atol: float = 1e-9) -> bool:
        """Whether pinned terms match nominal and the scaled offset is within the radius."""
        d = np.asarray(w, np.float64).reshape(self.dim) - self.nominal
        pinned = self.scales == 0
        if np.any(np.abs(d[pinned]) > atol):
            return False
        u = d[~pinned] / self.scales[~pinned]
        return bool(np.linalg.norm(u) <= self.radius * (1 + 1e-12) + atol)

    def points(self) -> dict[str, FloatArray]:
        """None: a ball has no finite set of extreme points (evaluate its worst case instead)."""
        return {}


def current_spec(spec: Any) -> Any:
    """``spec`` with its older key ``kind`` (the name ``shape`` had in presets, run
    configs and checkpoints written before it) renamed ``shape``, in its place among
    the keys, so that a config written again reads as the user wrote it; anything
    not a table comes back unchanged (for :func:`make_weight_set` to refuse). Both
    names at once are refused."""
    if not isinstance(spec, Mapping) or "kind" not in spec:
        return spec
    if "shape" in spec:
        raise ConfigError("uncertainty spec: 'kind' is the older name of 'shape'; give one of them")
    return {("shape" if k == "kind" else k): v for k, v in spec.items()}


def make_weight_set(
    spec: Mapping[str, Any], term_names: Sequence[str], nominal: Mapping[str, float]
) -> WeightSet:
    """A set from a plain spec (the form a preset holds). Weight tables map term names to numbers.
    The set's ``shape`` is one of:

    * ``{"shape": "nominal"}``: the nominal weighting alone (robust = MADDPG);
    * ``{"shape": "hull", "vertices": {name: {term: w}, ...}}`` (or a list of tables);
      ``"include_nominal": true`` adds the nominal weighting as a vertex;
    * ``{"shape": "box", "radii": {term: r} | r}`` around the nominal weighting;
    * ``{"shape": "ball", "radius": r, "scales": {term: s}}`` around it (scales
      default to 1 for every term; a term left out of a given ``scales`` table is pinned).

    The older key ``kind`` is read as ``shape`` (:func:`current_spec`).
    """
    names = check_term_names(term_names)
    nom = weight_vector(nominal, names, "nominal_weights")
    spec = current_spec(spec)
    if not isinstance(spec, Mapping) or "shape" not in spec:
        raise ConfigError(f"uncertainty spec must be a table with a 'shape', got {spec!r}")
    shape = spec["shape"]
    allowed = {
        "nominal": {"shape"},
        "hull": {"shape", "vertices", "include_nominal"},
        "box": {"shape", "radii"},
        "ball": {"shape", "radius", "scales"},
    }
    if shape not in allowed:
        raise ConfigError(f"unknown uncertainty shape {shape!r}; use one of {sorted(allowed)}")
    extra = sorted(set(spec) - allowed[shape])
    if extra:
        raise ConfigError(f"uncertainty shape {shape!r} takes no key(s) {extra}")
    if shape == "nominal":
        return HullWeightSet(names, nom[None], nom, ("nominal",))
    if shape == "hull":
        raw = spec.get("vertices")
        if isinstance(raw, Mapping):
            tables = [(str(k), v) for k, v in raw.items()]
        elif isinstance(raw, Sequence) and not isinstance(raw, str):
            tables = [(f"v{k}", v) for k, v in enumerate(raw)]
        else:
            raise ConfigError("hull needs 'vertices': a table {name: {term: weight}} or a list")
        if spec.get("include_nominal", False):
            tables.append(("nominal", nominal))
        if not tables:
            raise ConfigError("hull needs at least one vertex")
        verts = [weight_vector(v, names, f"hull vertex {n!r}") for n, v in tables]
        return HullWeightSet(names, np.stack(verts), nom, [n for n, _ in tables])
    if shape == "box":
        radii = spec.get("radii")
        if isinstance(radii, Mapping):
            r = weight_vector(radii, names, "box radii")
        elif isinstance(radii, int | float):
            r = np.full(len(names), float(radii))
        else:
            raise ConfigError("box needs 'radii': a number or a table {term: radius}")
        return BoxWeightSet(names, nom, r)
    if "radius" not in spec:
        raise ConfigError("ball needs a 'radius'")
    scales = spec.get("scales")
    s = None if scales is None else weight_vector(scales, names, "ball scales")
    return BallWeightSet(names, nom, float(spec["radius"]), s)


# ---------------------------------------------------------------- nature
