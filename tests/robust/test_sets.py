"""Uncertainty sets: exact worst cases, natures stay inside, spec errors."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import given, settings
from hypothesis import strategies as st

from robust_marl.common.nets import init_module
from robust_marl.robust.nature import NatureNet
from robust_marl.robust.weight_sets import (
    BallWeightSet,
    BoxWeightSet,
    HullWeightSet,
    WeightSet,
    current_spec,
    make_weight_set,
    weight_vector,
    weighted_sum,
)

NAMES = ("progress", "center", "crash")
NOMINAL = {"progress": 1.0, "center": 0.1, "crash": -5.0}

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


def hull(seed: int, k: int = 3) -> HullWeightSet:
    v = np.random.default_rng(seed).normal(size=(k, len(NAMES)))
    return HullWeightSet(NAMES, v)


def box(seed: int) -> BoxWeightSet:
    rng = np.random.default_rng(seed)
    return BoxWeightSet(NAMES, rng.normal(size=3), rng.uniform(0.0, 2.0, size=3))


def ball(seed: int) -> BallWeightSet:
    rng = np.random.default_rng(seed)
    scales = rng.uniform(0.0, 2.0, size=3)
    scales[rng.integers(3)] = 0.0  # one pinned term
    return BallWeightSet(NAMES, rng.normal(size=3), float(rng.uniform(0.1, 2.0)), scales)


MAKERS = {"hull": hull, "box": box, "ball": ball}


@settings(max_examples=40, deadline=None)
@given(
    set_shape=st.sampled_from(sorted(MAKERS)),
    set_seed=st.integers(0, 2**16),
    raw=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=3, max_size=3),
)
def test_any_raw_vector_maps_inside_the_set(
    set_shape: str, set_seed: int, raw: list[float]
) -> None:
    s = MAKERS[set_shape](set_seed)
    z = torch.tensor(raw[: s.param_dim], dtype=torch.float32)
    w = s.weights_from_raw(z[None])[0].numpy()
    assert w.shape == (3,) and np.all(np.isfinite(w))
    assert s.contains(w, atol=1e-7), (set_shape, raw, w)


@settings(max_examples=25, deadline=None)
@given(
    set_shape=st.sampled_from(sorted(MAKERS)),
    set_seed=st.integers(0, 2**16),
    net_seed=st.integers(0, 2**16),
    states=st.lists(st.lists(finite, min_size=4, max_size=4), min_size=1, max_size=8),
)
def test_nature_outputs_stay_inside_for_random_inputs(
    set_shape: str, set_seed: int, net_seed: int, states: list[list[float]]
) -> None:
    s = MAKERS[set_shape](set_seed)
    net = NatureNet([spaces.Box(-10, 10, (4,), np.float32)], s, hidden=(16,))
    init_module(net, torch.Generator().manual_seed(net_seed))
    with torch.no_grad():  # large weights push outputs to the set's boundary
        for p in net.parameters():
            p.mul_(50.0)
        w = net([torch.tensor(states, dtype=torch.float32)]).numpy()
    for row in w:
        assert s.contains(row, atol=1e-7), (set_shape, row)


def brute_force_min(s: WeightSet, t: np.ndarray, rng: np.random.Generator) -> float:
    """min of w . t over many points of the set (an upper bound on the true minimum)."""
    if isinstance(s, HullWeightSet):
        lam = rng.dirichlet(np.ones(len(s.vertices)), size=4000)
        pts = lam @ s.vertices
    else:
        raw = torch.from_numpy(rng.normal(size=(4000, s.param_dim)) * 5.0)
        pts = s.weights_from_raw(raw).numpy()
    if isinstance(s, BoxWeightSet):
        corners = itertools.product(
            *[(c - r, c + r) for c, r in zip(s.nominal, s.radii, strict=True)]
        )
        pts = np.vstack([pts, np.array(list(corners))])
    return float(np.min(pts @ t))


@pytest.mark.parametrize("set_shape", sorted(MAKERS))
def test_worst_case_is_exact(set_shape: str) -> None:
    rng = np.random.default_rng(0)
    for seed in range(20):
        s = MAKERS[set_shape](seed)
        t = rng.normal(size=3)
        w, value = s.worst_case(t)
        assert s.contains(w, atol=1e-9)
        assert value == pytest.approx(float(w @ t), abs=1e-12)
        # No point of the set does better, and sampling gets close to it.
        sampled = brute_force_min(s, t, rng)
        assert value <= sampled + 1e-9
        assert sampled - value < 0.05 * (1 + abs(value))
    # Batched: one worst case per row.
    s = MAKERS[set_shape](1)
    ts = rng.normal(size=(5, 3))
    _, values = s.worst_case(ts)
    assert values.shape == (5,)
    assert np.allclose(values, [s.worst_value(t) for t in ts])


def test_worst_case_closed_forms() -> None:
    h = HullWeightSet(NAMES, [[1, 0, 0], [0, 1, 0]], vertex_names=["a", "b"])
    w, v = h.worst_case([2.0, 3.0, 7.0])
    assert np.array_equal(w, [1, 0, 0]) and v == 2.0
    b = BoxWeightSet(NAMES, [1.0, 0.1, -5.0], [0.5, 0.0, 2.0])
    w, v = b.worst_case([1.0, 1.0, 1.0])
    assert np.allclose(w, [0.5, 0.1, -7.0]) and v == pytest.approx(-6.4)
    ball_ = BallWeightSet(NAMES, [0.0, 0.0, 0.0], 2.0, [1.0, 1.0, 0.0])
    w, v = ball_.worst_case([3.0, 4.0, 100.0])
    assert np.allclose(w, [-1.2, -1.6, 0.0]) and v == pytest.approx(-10.0)


def test_points_vertices_and_corners() -> None:
    h = make_weight_set(
        {"shape": "hull", "vertices": {"fast": {"progress": 2}, "safe": {"crash": -20}},
         "include_nominal": True},
        NAMES, NOMINAL,
    )  # fmt: skip
    assert list(h.points()) == ["fast", "safe", "nominal"]
    assert np.array_equal(h.points()["nominal"], [1.0, 0.1, -5.0])
    b = make_weight_set({"shape": "box", "radii": {"progress": 0.5, "crash": 2}}, NAMES, NOMINAL)
    corners = b.points()
    assert len(corners) == 4 and "progress-,crash-" in corners
    assert np.allclose(corners["progress-,crash-"], [0.5, 0.1, -7.0])
    assert make_weight_set({"shape": "ball", "radius": 1.0}, NAMES, NOMINAL).points() == {}


@pytest.mark.parametrize(
    "spec",
    [
        {"shape": "nominal"},
        {"shape": "hull", "vertices": [NOMINAL]},
        {"shape": "box", "radii": 0.0},
        {"shape": "ball", "radius": 0.0},
    ],
)
def test_singleton_sets_map_to_the_nominal_point_exactly(spec: dict) -> None:
    s = make_weight_set(spec, NAMES, NOMINAL)
    assert s.is_singleton
    raw = torch.randn(7, s.param_dim, generator=torch.Generator().manual_seed(0)) * 10
    w = s.weights_from_raw(raw)
    nominal = torch.tensor([1.0, 0.1, -5.0], dtype=torch.float64)
    assert w.dtype == torch.float64 and torch.equal(w, nominal.expand(7, 3))


def test_weighted_sum_matches_python_sum_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    w = rng.normal(size=(50, 6))
    t = rng.normal(size=(50, 6)) * 10
    got = weighted_sum(torch.from_numpy(w), torch.from_numpy(t)).numpy()
    want = [
        sum(float(a) * float(b) for a, b in zip(wr, tr, strict=True))
        for wr, tr in zip(w, t, strict=True)
    ]
    assert got.tolist() == want


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"shape": "cube"}, "unknown uncertainty shape"),
        ({"radius": 1.0}, "'shape'"),
        ({"kind": "box", "shape": "box", "radii": 1.0}, "'kind' is the older name of 'shape'"),
        ({"shape": "hull", "vertices": {"a": {"speed": 1.0}}}, r"unknown reward term.*speed"),
        ({"shape": "hull"}, "vertices"),
        ({"shape": "box", "radii": {"crash": -1.0}}, "radii must be finite and >= 0"),
        ({"shape": "box"}, "radii"),
        ({"shape": "ball"}, "radius"),
        ({"shape": "ball", "radius": -1}, "radius must be finite"),
        ({"shape": "ball", "radius": 1, "radii": 2}, "takes no key"),
    ],
)
def test_bad_specs_are_clear_errors(spec: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_weight_set(spec, NAMES, NOMINAL)


@pytest.mark.parametrize(
    "spec",
    [
        {"shape": "nominal"},
        {"shape": "hull", "vertices": {"fast": {"progress": 2}}, "include_nominal": True},
        {"shape": "box", "radii": {"progress": 0.5, "crash": 2}},
        {"shape": "ball", "radius": 1.0, "scales": {"crash": 2.0}},
    ],
)
def test_the_older_key_kind_still_reads_as_shape(spec: dict) -> None:
    """Presets, run configs and checkpoints written before ``shape`` name it ``kind``."""
    old = {("kind" if k == "shape" else k): v for k, v in spec.items()}
    assert "shape" not in old
    new_set, old_set = make_weight_set(spec, NAMES, NOMINAL), make_weight_set(old, NAMES, NOMINAL)
    assert type(old_set) is type(new_set)
    terms = np.array([[0.3, -1.0, 2.0], [1.0, 0.5, -0.2]])
    for got, want in zip(old_set.worst_case(terms), new_set.worst_case(terms), strict=True):
        assert np.array_equal(got, want)
    assert current_spec(old) == spec and list(current_spec(old)) == list(spec)  # same order


def test_bad_term_tables_are_clear_errors() -> None:
    with pytest.raises(ValueError, match="unknown reward term"):
        weight_vector({"lap": 1.0}, NAMES)
    with pytest.raises(ValueError, match="duplicates"):
        HullWeightSet(("a", "a"), [[1.0, 0.0]])
    with pytest.raises(ValueError, match="empty"):
        BoxWeightSet((), [], [])
    with pytest.raises(ValueError, match="last axis 3"):
        hull(0).worst_case([1.0, 2.0])
    with pytest.raises(ValueError, match="corners"):
        BoxWeightSet(tuple(f"t{k}" for k in range(7)), np.zeros(7), np.ones(7)).points()


def test_soft_worst_case_closed_forms_and_limits() -> None:
    h = HullWeightSet(NAMES, [[1, 0, 0], [0, 1, 0]], vertex_names=["a", "b"])
    # Two vertices: p_a = sigmoid((v_b - v_a) / tau) = 1 / (1 + e^-1) at v = (0, 1), tau = 1.
    w, v = h.soft_worst_case([0.0, 1.0, 5.0], 1.0)
    p = 1 / (1 + np.exp(-1.0))
    assert np.allclose(w, [p, 1 - p, 0]) and v == pytest.approx(1 - p, abs=1e-12)
    # Batched and shifted: only the gap between vertex values matters.
    w2, v2 = h.soft_worst_case([[0.0, 1.0, 0.0], [10.0, 11.0, 0.0]], 1.0)
    assert np.allclose(w2, [[p, 1 - p, 0]] * 2) and np.allclose(v2, [1 - p, 11 - p])
    rng = np.random.default_rng(3)
    s = hull(2, k=4)
    k = s.vertices.shape[0]
    for t in rng.normal(size=(20, 3)):
        w_exact, worst = s.worst_case(t)
        # tau -> 0: the exact worst vertex (huge gaps, no overflow).
        w0, v0 = s.soft_worst_case(t, 1e-12)
        assert np.allclose(w0, w_exact, atol=1e-12) and v0 == pytest.approx(worst, abs=1e-12)
        for tau in (0.05, 0.5, 5.0):
            w_t, v_t = s.soft_worst_case(t, tau)
            assert s.contains(w_t, atol=1e-9)
            assert v_t == pytest.approx(float(w_t @ t), abs=1e-12)
            # Never below the exact worst case, at most tau * log(K) above it.
            assert worst - 1e-12 <= v_t <= worst + tau * np.log(k) + 1e-12
        # tau -> inf: the vertices' mean.
        w_inf, _ = s.soft_worst_case(t, 1e12)
        assert np.allclose(w_inf, s.vertices.mean(axis=0), atol=1e-9)
    with pytest.raises(ValueError, match="temperature must be > 0"):
        h.soft_worst_case([0.0, 1.0, 0.0], 0.0)
