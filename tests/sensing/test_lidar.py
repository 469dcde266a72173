"""The lidar: exact ray-segment distances, DeepRacer's readings and sector outputs, in the envs."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from racing import make_env
from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv
from racing.errors import RacingError
from racing.sensing.lidar import Lidar, LidarConfig, rectangle_segments, sector_output
from racing.sim.track import Track, get_track

EXACT = LidarConfig(noise_std=0.0, resolution=0.0)


def _reference(segs: np.ndarray, x: float, y: float, yaw: float, angles: np.ndarray) -> np.ndarray:
    """Nearest hit per beam over every segment at once (no grid), inf when none within 12 m."""
    d = np.stack([np.cos(yaw + angles), np.sin(yaw + angles)], axis=1)[:, None, :]  # (R, 1, 2)
    a, e = segs[None, :, :2], segs[None, :, 2:]
    w = a - np.array([x, y])
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / den
        u = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / den
    t = np.where((den != 0) & (t >= 0) & (u >= 0) & (u <= 1), t, np.inf).min(axis=1)
    return np.where(t < 12.0, t, np.inf)


@pytest.mark.parametrize(
    "name", ["reinvent2018", "hairpins", "Tokyo_Training_track", "Straight_track"]
)
def test_distances_are_the_exact_nearest_ray_segment_hits(name: str) -> None:
    track = get_track(name)
    lidar = Lidar(track, EXACT)
    rng = np.random.default_rng(0)
    for k in range(60):
        x, y, yaw = track.pose_point(rng.uniform(0, track.length), rng.uniform(-0.2, 0.2))
        yaw += rng.uniform(-1.0, 1.0)
        if k % 4 == 0:  # well off the track, outside the grid: beams enter it from outside
            x, y = x + rng.uniform(-15, 15), y + rng.uniform(-15, 15)
        extra = np.array(
            rectangle_segments(x + 0.9, y - 0.2, 0.7, 0.5, 0.4)
            + rectangle_segments(x - 0.5, y + 0.6, -0.3, 0.3, 0.2)
        )
        got = lidar.distances(x, y, yaw, extra)
        want = _reference(np.concatenate([lidar.segments, extra]), x, y, yaw, EXACT.angles())
        np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
        np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], atol=1e-12)


def test_a_corridor_reads_its_half_width_over_the_sine() -> None:
    # An open straight 1 m wide, 40 m long: from its middle, beam theta meets a wall at
    # 0.5 / |sin theta|; straight ahead and behind there is no wall within 12 m.
    x = np.linspace(0.0, 40.0, 81)
    data = np.stack([x, 0 * x, x, 0 * x + 0.5, x, 0 * x - 0.5], axis=1)
    track = Track.from_array(data, name="corridor")
    config = LidarConfig(samples=61, noise_std=0.0, resolution=0.0)
    theta = config.angles()
    got = Lidar(track, config).distances(20.0, 0.1, 0.0)
    with np.errstate(divide="ignore"):
        wall = np.where(np.sin(theta) > 0, 0.4, 0.6) / np.abs(np.sin(theta))
    want = np.where(wall < 12.0, wall, np.inf)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert theta[0] == pytest.approx(math.radians(-150)) and theta[-1] == pytest.approx(
        math.radians(150)
    )
    # Readings: no hit reads the maximum range.
    readings = Lidar(track, config).ranges(20.0, 0.1, 0.0)
    assert readings[30] == 12.0


def test_readings_have_deepracers_noise_resolution_and_range() -> None:
    track = get_track("reinvent2018")
    cfg = LidarConfig()
    assert (cfg.samples, cfg.min_range, cfg.max_range, cfg.resolution, cfg.noise_std) == (
        64, 0.15, 12.0, 0.01, 0.01,
    )  # fmt: skip
    lidar = Lidar(track, cfg)
    x, y, yaw = track.pose_point(2.0, 0.1)
    exact = Lidar(track, EXACT).ranges(x, y, yaw)
    scans = np.stack([lidar.ranges(x, y, yaw, rng=np.random.default_rng(s)) for s in range(300)])
    np.testing.assert_allclose(scans / 0.01, np.round(scans / 0.01), atol=1e-9)  # 1 cm steps
    err = (scans - exact)[:, exact < 11.9]
    assert abs(err.mean()) < 0.002
    assert 0.0095 < err.std() < 0.0115  # sd 0.01 m, plus the rounding's 0.0029
    again = lidar.ranges(x, y, yaw, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(again, scans[3])  # seeded: the same scan
    assert scans.min() >= 0.15 and scans.max() <= 12.0
    # A wall nearer than the minimum range reads the minimum.
    wall = np.array(
        [
            [
                x + 0.05 * math.cos(yaw) - 1.0 * math.sin(yaw),
                y + 0.05 * math.sin(yaw) + math.cos(yaw),
                2 * math.sin(yaw),
                -2 * math.cos(yaw),
            ]
        ]
    )
    near = Lidar(track, EXACT).ranges(x, y, yaw, wall)
    assert near[31] == 0.15 and near[32] == 0.15


def test_sector_outputs_follow_deepracers_filters() -> None:
    ranges = np.full(64, 12.0)
    ranges[3] = 0.3  # sector 0: something at 0.3 m
    ranges[12] = 0.49  # sector 1: just inside SECTOR_LIDAR's 0.5 m
    ranges[20] = 0.5  # sector 2: at 0.5 m, not inside
    ranges[40] = 1.99  # sector 5: in the last bin below 2.0 m
    ranges[50] = 2.0  # sector 6: at the clip distance: nothing detected
    sector = sector_output(LidarConfig(output="SECTOR_LIDAR"), ranges)
    np.testing.assert_array_equal(sector, [1, 1, 0, 0, 0, 0, 0, 0])
    disc = sector_output(LidarConfig(output="DISCRETIZED_SECTOR_LIDAR"), ranges).reshape(8, 8)
    want = np.zeros((8, 8))
    want[0, 1] = 1  # floor(0.3 / 0.25)
    want[1, 1] = 1  # floor(0.49 / 0.25)
    want[2, 2] = 1  # floor(0.5 / 0.25)
    want[5, 7] = 1  # floor(1.99 / 0.25)
    np.testing.assert_array_equal(disc, want)
    assert LidarConfig(output="DISCRETIZED_SECTOR_LIDAR", clip_distance=4.0).clip == 4.0
    with pytest.raises(RacingError, match="split evenly"):
        LidarConfig(output="SECTOR_LIDAR", samples=60, sectors=8)
    with pytest.raises(RacingError, match="lidar output"):
        LidarConfig(output="RADAR")  # type: ignore[arg-type]


def test_the_env_lidar_sees_boxes_and_bot_cars() -> None:
    options = {
        "observation": "lidar",
        "lidar": {"noise_std": 0.0, "resolution": 0.0},
        "random_start": False,
        "obstacles": {"placement": "explicit", "positions": [[8.0, "inner"]], "size": [0.5, 0.4]},
        "bots": [{"speed": 0.5, "lane": "outer", "lane_changes": False}],
    }
    env = RaceEnv("oval", **options)
    obs, _ = env.reset(seed=0)
    core = env.core
    assert core is not None
    world = core.world
    me = world.car_state(0)
    sides = rectangle_segments(*world.box_pose(0), *world.box_sizes[0])
    bot = world.car_state(1)
    sides += rectangle_segments(bot.x, bot.y, bot.yaw, 0.30, 0.20)
    lidar = Lidar(env.track, EXACT)
    want = np.minimum(
        _reference(
            np.concatenate([lidar.segments, np.array(sides)]), me.x, me.y, me.yaw, EXACT.angles()
        ),
        12.0,
    )
    np.testing.assert_allclose(obs, np.clip(want, 0.15, 12.0), atol=1e-5)  # float32
    bare = np.minimum(lidar.distances(me.x, me.y, me.yaw), 12.0)
    assert np.sum(obs < bare - 0.05) >= 2  # the box and the bot shorten beams
    env.close()


def test_lidar_observations_pass_check_env_and_repeat_with_the_seed() -> None:
    for options in (
        {"observation": "lidar"},
        {"observation": "lidar", "lidar": {"output": "DISCRETIZED_SECTOR_LIDAR"}},
        {"observation": "camera_lidar", "camera": {"width": 64, "height": 48}},
    ):
        env = make_env("time_trial", track="oval", **options)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env, skip_render_check=True)
        a, _ = env.reset(seed=5)
        b, _ = env.reset(seed=5)
        a, b = (o["lidar"] if isinstance(o, dict) else o for o in (a, b))
        np.testing.assert_array_equal(a, b)
        env.close()


def test_multicar_cars_see_each_other() -> None:
    env = MultiCarRaceEnv(
        "oval", num_cars=2, observation="lidar", lidar={"noise_std": 0.0, "resolution": 0.0}
    )
    obs, _ = env.reset(seed=0)
    core = env.core
    assert core is not None
    lidar = Lidar(env.track, EXACT)
    for i, agent in enumerate(env.possible_agents):
        me, other = core.world.car_state(i), core.world.car_state(1 - i)
        car = np.array(rectangle_segments(other.x, other.y, other.yaw, 0.30, 0.20))
        want = _reference(np.concatenate([lidar.segments, car]), me.x, me.y, me.yaw, EXACT.angles())
        np.testing.assert_allclose(
            obs[agent], np.clip(np.minimum(want, 12.0), 0.15, 12.0), atol=1e-5
        )
    # The car behind (car 1) sees the one ahead in its forward beams.
    bare = lidar.distances(*(lambda s: (s.x, s.y, s.yaw))(core.world.car_state(1)))
    assert np.any(obs["car_1"][16:48] < np.minimum(bare, 12.0)[16:48] - 0.1)
    env.close()
