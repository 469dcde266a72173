"""Encoders, heads, initialisation and action scaling."""

import numpy as np
import pytest
import torch
from gymnasium import spaces

from robust_marl.common.nets import (
    ActionScaler,
    Actor,
    CentralCritic,
    CNNSpec,
    build_encoder,
    init_module,
    obs_to_tensor,
    soft_update,
)

IMG = spaces.Box(0, 255, (48, 64, 2), np.uint8)
VEC = spaces.Box(-1.0, 1.0, (5,), np.float32)


def _batch(space: spaces.Space, n: int) -> object:
    if isinstance(space, spaces.Dict):
        return {k: _batch(s, n) for k, s in space.spaces.items()}
    space.seed(0)
    return np.stack([space.sample() for _ in range(n)])


def test_encoders_have_declared_width() -> None:
    for space in (IMG, VEC, spaces.Dict({"camera": IMG, "state": VEC})):
        enc = build_encoder(space)
        out = enc(obs_to_tensor(space, _batch(space, 3)))
        assert out.shape == (3, enc.out_dim)


def test_image_encoder_keeps_uint8_and_scales_inside() -> None:
    enc = build_encoder(IMG)
    x = obs_to_tensor(IMG, np.full((2, 48, 64, 2), 255, np.uint8))
    assert isinstance(x, torch.Tensor) and x.dtype == torch.uint8
    # A uint8 frame of 255s encodes like a float frame of ones: /255 happens inside.
    ref = enc.fc(enc.conv(torch.ones(2, 2, 48, 64)))
    torch.testing.assert_close(enc(x), ref, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("size", [(84, 84), (48, 64)])
def test_default_cnn_fits_camera_sizes(size: tuple[int, int]) -> None:
    space = spaces.Box(0, 255, (*size, 1), np.uint8)
    assert build_encoder(space).out_dim == CNNSpec().out_dim


def test_cnn_too_deep_for_frame_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="too deep"):
        build_encoder(spaces.Box(0, 255, (16, 16, 1), np.uint8))


def test_init_from_generator_is_reproducible() -> None:
    nets = []
    for seed in (3, 3, 4):
        net = Actor(VEC, 2)
        init_module(net, torch.Generator().manual_seed(seed))
        nets.append(torch.cat([p.flatten() for p in net.parameters()]))
    assert torch.equal(nets[0], nets[1])
    assert not torch.equal(nets[0], nets[2])


def test_actor_bounded_and_critic_scalar() -> None:
    actor = Actor(VEC, 3)
    obs = torch.randn(7, 5, generator=torch.Generator().manual_seed(0)) * 100
    a = actor(obs)
    assert a.shape == (7, 3) and a.abs().max() <= 1.0
    critic = CentralCritic([VEC, VEC], 6)
    assert critic([obs, obs], torch.zeros(7, 6)).shape == (7,)


def test_soft_update_moves_target_by_tau() -> None:
    src, tgt = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    before = tgt.weight.detach().clone()
    soft_update(tgt, src, 0.25)
    assert torch.allclose(tgt.weight, 0.75 * before + 0.25 * src.weight)


def test_action_scaler_round_trip_and_validation() -> None:
    box = spaces.Box(np.array([-30.0, 0.1], np.float32), np.array([30.0, 4.0], np.float32))
    sc = ActionScaler(box)
    np.testing.assert_allclose(sc.to_env(np.array([-1.0, 1.0])), [-30.0, 4.0])
    np.testing.assert_allclose(sc.to_env(np.array([5.0, -5.0])), [30.0, 0.1], rtol=1e-6)
    u = np.array([0.3, -0.7], np.float32)
    np.testing.assert_allclose(sc.to_unit(sc.to_env(u)), u, atol=1e-6)
    with pytest.raises(ValueError, match="finite bounds"):
        ActionScaler(spaces.Box(-np.inf, np.inf, (1,)))
    with pytest.raises(ValueError, match="1-d continuous Box"):
        ActionScaler(spaces.Discrete(3))
