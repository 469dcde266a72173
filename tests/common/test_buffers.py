"""Replay buffer: frame-once layout, episode ends, wrap-around, sampling, accounting."""

from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces

from robust_marl.common.buffers import MultiAgentBatch, MultiAgentReplayBuffer
from robust_marl.common.checkpoint import load_checkpoint, save_checkpoint

AGENTS = ["a", "b"]
IMG = spaces.Box(0, 255, (4, 4, 1), np.uint8)


def _obs(k: int) -> dict[str, np.ndarray]:
    """Joint observation number k: every pixel encodes k (mod 256) and the agent."""
    return {a: np.full((4, 4, 1), (k + 100 * i) % 256, np.uint8) for i, a in enumerate(AGENTS)}


def _fill(buf: MultiAgentReplayBuffer, n: int, seed: int) -> list[dict]:
    """Random episodes (ends by termination or truncation); returns the naive transition log."""
    rng = np.random.default_rng(seed)
    log: list[dict] = []
    k = 0
    obs = _obs(k)
    for t in range(n):
        k += 1
        nxt = _obs(k)
        end = rng.random() < 0.2
        term = end and rng.random() < 0.5
        trunc = end and not term
        act = {a: np.array([t, -t], np.float32) for a in AGENTS}
        rew = {a: float(t) + i for i, a in enumerate(AGENTS)}
        terms = {"a": term, "b": False}
        buf.add(obs, act, rew, nxt, terms, dict.fromkeys(AGENTS, trunc))
        log.append({"obs": obs, "next": nxt, "rew": rew, "term": terms})
        if end:
            k += 1
            obs = _obs(k)  # reset obs, a new frame
        else:
            obs = nxt
    return log


def _check_against_log(buf: MultiAgentReplayBuffer, log: list[dict]) -> int:
    idx = np.flatnonzero(buf._valid)
    batch = buf.gather(idx)
    for j in range(len(idx)):
        t = int(batch.actions["a"][j, 0])
        ref = log[t]
        for i, a in enumerate(AGENTS):
            assert np.array_equal(batch.obs[a][j].numpy(), ref["obs"][a])
            assert np.array_equal(batch.next_obs[a][j].numpy(), ref["next"][a])
            assert float(batch.rewards[a][j]) == ref["rew"][a] == t + i
            assert float(batch.terminated[a][j]) == float(ref["term"][a])
    return len(idx)


def test_every_stored_transition_matches_the_log_without_wrap() -> None:
    buf = MultiAgentReplayBuffer(AGENTS, dict.fromkeys(AGENTS, IMG), dict.fromkeys(AGENTS, 2), 1000)
    log = _fill(buf, 300, seed=0)
    assert _check_against_log(buf, log) == len(buf) == 300


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_wrap_around_keeps_only_consistent_transitions(seed: int) -> None:
    buf = MultiAgentReplayBuffer(AGENTS, dict.fromkeys(AGENTS, IMG), dict.fromkeys(AGENTS, 2), 37)
    log = _fill(buf, 500, seed=seed)
    n = _check_against_log(buf, log)
    # Each slot is a transition except episode-final observations and the open slot.
    assert 20 <= n <= 36
    newest = buf.gather(np.flatnonzero(buf._valid))
    assert int(newest.actions["a"][:, 0].max()) == 499


def test_frames_stored_once_and_bytes_per_transition_two_cars_84x84() -> None:
    cam = spaces.Box(0, 255, (84, 84, 2), np.uint8)  # grayscale, two stacked frames
    cap = 1000
    buf = MultiAgentReplayBuffer(AGENTS, dict.fromkeys(AGENTS, cam), dict.fromkeys(AGENTS, 2), cap)
    frame_bytes = 84 * 84 * 2
    obs_bytes = sum(arr.nbytes for a in AGENTS for arr in buf._obs[a].arrays.values())
    assert obs_bytes == cap * 2 * frame_bytes  # one copy per slot, no separate next_obs
    per = buf.bytes_per_transition
    # actions 2x2 float32, rewards and flags 2x2 float32, valid flag 1 byte
    assert per == 2 * frame_bytes + 2 * (2 * 4 + 4 + 4) + 1
    assert per < 0.51 * (2 * 2 * frame_bytes)  # about half of storing obs and next_obs


def test_sampling_uses_the_given_generator() -> None:
    buf = MultiAgentReplayBuffer(AGENTS, dict.fromkeys(AGENTS, IMG), dict.fromkeys(AGENTS, 2), 200)
    _fill(buf, 150, seed=0)
    b1 = buf.sample(32, np.random.default_rng(7))
    b2 = buf.sample(32, np.random.default_rng(7))
    b3 = buf.sample(32, np.random.default_rng(8))
    assert isinstance(b1, MultiAgentBatch)
    assert b1.obs["a"].dtype == torch.uint8 and b1.obs["a"].shape == (32, 4, 4, 1)
    assert torch.equal(b1.actions["a"], b2.actions["a"])
    assert not torch.equal(b1.actions["a"], b3.actions["a"])


def test_dict_obs_state_and_extras() -> None:
    space = spaces.Dict({"camera": IMG, "state": spaces.Box(-1, 1, (3,), np.float32)})
    buf = MultiAgentReplayBuffer(
        AGENTS, dict.fromkeys(AGENTS, space), dict.fromkeys(AGENTS, 1), 10, state_dim=2,
        extra_specs={"terms": ((3,), np.float32)},
    )  # fmt: skip

    def obs(k: int) -> dict:
        return {
            a: {"camera": np.full((4, 4, 1), k, np.uint8), "state": np.full(3, k, np.float32)}
            for a in AGENTS
        }

    with pytest.raises(ValueError, match="extras"):
        buf.add(obs(0), dict.fromkeys(AGENTS, np.zeros(1)), dict.fromkeys(AGENTS, 0.0), obs(1),
                dict.fromkeys(AGENTS, False), dict.fromkeys(AGENTS, False), np.zeros(2), np.ones(2))  # fmt: skip
    buf = MultiAgentReplayBuffer(
        AGENTS, dict.fromkeys(AGENTS, space), dict.fromkeys(AGENTS, 1), 10, state_dim=2,
        extra_specs={"terms": ((3,), np.float32)},
    )  # fmt: skip
    extras = {"terms": {a: np.array([1.0, 2.0, 3.0]) for a in AGENTS}}
    buf.add(obs(5), dict.fromkeys(AGENTS, np.zeros(1)), dict.fromkeys(AGENTS, 0.0), obs(6),
            dict.fromkeys(AGENTS, False), dict.fromkeys(AGENTS, True), np.zeros(2), np.ones(2), extras)  # fmt: skip
    b = buf.sample(4, np.random.default_rng(0))
    assert isinstance(b.obs["a"], dict)
    assert (
        int(b.obs["a"]["camera"][0, 0, 0, 0]) == 5
        and int(b.next_obs["b"]["camera"][0, 0, 0, 0]) == 6
    )
    assert float(b.next_obs["a"]["state"][0, 0]) == 6.0
    assert b.state is not None and b.next_state is not None
    assert torch.equal(b.next_state[0], torch.ones(2))
    assert torch.equal(b.extras["terms"]["b"][0], torch.tensor([1.0, 2.0, 3.0]))


def test_errors_are_clear() -> None:
    with pytest.raises(ValueError, match="capacity"):
        MultiAgentReplayBuffer(AGENTS, dict.fromkeys(AGENTS, IMG), dict.fromkeys(AGENTS, 1), 1)
    buf = MultiAgentReplayBuffer(
        AGENTS, dict.fromkeys(AGENTS, IMG), dict.fromkeys(AGENTS, 1), 8, state_dim=3
    )
    with pytest.raises(ValueError, match="empty"):
        buf.sample(1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="state"):
        buf.add(_obs(0), dict.fromkeys(AGENTS, np.zeros(1)), dict.fromkeys(AGENTS, 0.0), _obs(1),
                dict.fromkeys(AGENTS, False), dict.fromkeys(AGENTS, False))  # fmt: skip


def _image_buffer(capacity: int) -> MultiAgentReplayBuffer:
    return MultiAgentReplayBuffer(
        AGENTS, dict.fromkeys(AGENTS, IMG), dict.fromkeys(AGENTS, 2), capacity
    )


def test_state_dict_round_trip() -> None:
    a, b = _image_buffer(50), _image_buffer(50)
    _fill(a, 80, seed=4)
    b.load_state_dict(a.state_dict())
    r1, r2 = np.random.default_rng(1), np.random.default_rng(1)
    x, y = a.sample(16, r1), b.sample(16, r2)
    assert torch.equal(x.obs["a"], y.obs["a"]) and torch.equal(x.actions["b"], y.actions["b"])


def test_a_partly_filled_buffer_saves_only_what_it_holds() -> None:
    a, b = _image_buffer(1_000), _image_buffer(1_000)
    _fill(a, 30, seed=5)
    sd = a.state_dict()
    written = sd["written"]
    assert 30 <= written < 40  # transitions plus the slots of episode ends
    assert all(t.shape[0] == written for t in sd["arrays"].values())
    _fill(b, 900, seed=6)  # b held other data: loading replaces all of it
    b.load_state_dict(sd)
    r1, r2 = np.random.default_rng(2), np.random.default_rng(2)
    x, y = a.sample(64, r1), b.sample(64, r2)
    assert torch.equal(x.obs["a"], y.obs["a"]) and torch.equal(x.rewards["b"], y.rewards["b"])
    assert b.state_dict()["written"] == written
    # A checkpoint of the whole capacity (as older ones are) loads too.
    full = {**sd, "arrays": {k: torch.from_numpy(v.copy()) for k, v in a._all_arrays().items()}}
    del full["written"]
    c = _image_buffer(1_000)
    c.load_state_dict(full)
    z = c.sample(64, np.random.default_rng(2))
    assert torch.equal(x.obs["a"], z.obs["a"])


def test_an_empty_buffer_checkpoints(tmp_path: Path) -> None:
    """A learner saved before its first transition: zero-length arrays (1-d ones too)."""
    buf = _image_buffer(50)
    sd = buf.state_dict()
    assert sd["written"] == 0 and sd["arrays"]["rew/a"].shape == (0,)
    path = save_checkpoint(tmp_path / "empty.pt", {"kind": "test", "buffer": sd})
    other = _image_buffer(50)
    other.load_state_dict(load_checkpoint(path, "test")["buffer"])
    assert other.state_dict()["written"] == 0
