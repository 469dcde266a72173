"""The world's two stepping paths agree: coasting in Python when no car can touch
anything, PyBullet's contact solver when one might.

A car out of every other body's reach this step is moved by the same bicycle
model and the integration PyBullet does (position += velocity * dt, yaw += yaw
rate * dt); these tests drive worlds forced onto PyBullet's path beside worlds
free to coast, and check that trajectories and contacts match.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from racing.sim.track import get_track
from racing.sim.world import World

ATOL = 1e-9  # metres / radians over a few hundred steps (float rounding only)


def _forced_physics(world: World) -> World:
    """The same world, but every step goes through PyBullet's solver."""
    world._out_of_reach = lambda moving: False  # type: ignore[method-assign]
    return world


def _pose_in_bullet(world: World, index: int) -> tuple[float, float, float]:
    pos, orn = world.client.getBasePositionAndOrientation(world.car_ids[index])
    return pos[0], pos[1], world.client.getEulerFromQuaternion(orn)[2]


def test_coasting_matches_pybullet_integration() -> None:
    track = get_track("reinvent2018")
    free, forced = World(track), _forced_physics(World(track))
    x, y, yaw = (float(v) for v in track.pose_at(3.0))
    for w in (free, forced):
        w.add_car(x, y, yaw)
        w.reset_car(0, x, y, yaw, speed=0.5)
    rng = np.random.default_rng(0)
    for _ in range(300):
        steer, speed = float(rng.uniform(-30, 30)), float(rng.uniform(0.1, 4.0))
        for w in (free, forced):
            w.set_action(0, steer, speed)
            w.step()
        a, b = free.car_state(0), forced.car_state(0)
        for field in ("x", "y", "speed", "steering_deg", "vx", "vy", "yaw_rate"):
            assert getattr(a, field) == pytest.approx(getattr(b, field), abs=ATOL), field
        assert math.remainder(a.yaw - b.yaw, math.tau) == pytest.approx(0.0, abs=ATOL)
        # PyBullet holds the coasted pose too (cameras and later contact queries read it).
        for got, want in zip(_pose_in_bullet(free, 0), _pose_in_bullet(forced, 0), strict=True):
            assert math.remainder(got - want, math.tau) == pytest.approx(0.0, abs=ATOL)
    free.close()
    forced.close()


@pytest.mark.parametrize("obstacle", ["box", "oncoming_car"])
def test_contacts_are_not_missed_at_full_speed(obstacle: str) -> None:
    """A car driving at 4 m/s into a box (or a car coming the other way) touches it
    on the same step whether or not the far-apart steps coasted."""
    track = get_track("reinvent2018")
    x0, y0, yaw0 = (float(v) for v in track.pose_at(1.0))
    x1, y1, _ = (float(v) for v in track.pose_at(6.0))
    hit_steps = []
    coasted = []
    for w in (World(track), _forced_physics(World(track))):
        calls: list[int] = []

        def counting_coast(moving: list[int], w: World = w, calls: list[int] = calls) -> None:
            calls.append(1)
            World._coast(w, moving)

        w._coast = counting_coast  # type: ignore[method-assign]
        w.add_car(x0, y0, yaw0)
        aim = math.atan2(y1 - y0, x1 - x0)
        w.reset_car(0, x0, y0, aim, speed=4.0)
        if obstacle == "box":
            w.add_box(x1, y1, 0.0, size=(0.4, 0.4))
        else:
            w.add_car(x1, y1, aim + math.pi)
            w.reset_car(1, x1, y1, aim + math.pi, speed=4.0)
        hit = None
        for step in range(40):
            for i in range(w.num_cars):
                w.set_action(i, 0.0, 4.0)
            w.step()
            touched = w.car_hit_box(0) if obstacle == "box" else bool(w.car_hit_car(0))
            if touched:
                hit = step
                break
        w.close()
        assert hit is not None
        hit_steps.append(hit)
        coasted.append(len(calls))
    assert hit_steps[0] == hit_steps[1]
    assert coasted[0] > 0 and coasted[1] == 0  # the free world did coast while far apart
    assert 3 <= hit_steps[0] <= 20  # 5 m apart at 4 m/s (or 8 m/s closing): a few steps


def test_parked_cars_and_far_boxes_do_not_force_physics() -> None:
    track = get_track("oval")
    w = World(track)
    x, y, yaw = (float(v) for v in track.pose_at(0.5))
    w.add_car(x, y, yaw)
    w.add_car(-1000.0, -1000.0, 0.0)
    w.set_parked(1, True)
    bx, by, _ = (float(v) for v in track.pose_at(0.5 + track.length / 2))
    w.add_box(bx, by, 0.0)
    assert w._out_of_reach([0])
    w.move_box(0, x + 0.5, y, 0.0)  # a box just ahead: the solver must run
    assert not w._out_of_reach([0])
    w.close()


PUSH_ATOL = 0.05  # metres, radians, m/s after the first contact: see below


@pytest.mark.parametrize("seed", [0, 1, 2, 4, 6])
def test_crowded_random_driving_matches_forced_physics(seed: int) -> None:
    """Four cars close together, random commands (they bump into each other and a
    box): every step, the free world's contacts equal the forced world's; the states
    agree to rounding until the first contact and stay close after it. (Coasting and
    PyBullet round differently in the last bits, and while two cars push each other
    for many steps the contact solver amplifies that: millimetres and milliradians
    at seeds 0, 4 and 6.)"""
    track = get_track("reinvent2018")
    rng = np.random.default_rng(seed)
    worlds = [World(track), _forced_physics(World(track))]
    coasted = [0]
    coast = worlds[0]._coast

    def counting_coast(moving: list[int]) -> None:
        coasted[0] += 1
        coast(moving)

    worlds[0]._coast = counting_coast  # type: ignore[method-assign]
    start = float(rng.uniform(0, track.length))
    poses = [track.pose_at(start + 0.7 * k, 0.15 * (-1) ** k) for k in range(4)]
    bx, by, byaw = (float(v) for v in track.pose_at(start + 6.0))
    speeds = rng.uniform(0.5, 2.0, 4).tolist()
    for w in worlds:
        for k, (x, y, yaw) in enumerate(poses):
            w.add_car(float(x), float(y), float(yaw))
            w.reset_car(k, float(x), float(y), float(yaw), speed=speeds[k])
        w.add_box(bx, by, byaw)
    touched = False
    for _ in range(120):
        commands = [(float(rng.uniform(-30, 30)), float(rng.uniform(0.1, 4.0))) for _ in range(4)]
        for w in worlds:
            for k, cmd in enumerate(commands):
                w.set_action(k, *cmd)
            w.step()
        free, forced = worlds
        assert free._contacts == forced._contacts
        touched = touched or bool(forced._contacts)
        tol = PUSH_ATOL if touched else ATOL
        for k in range(4):
            a, b = free.car_state(k), forced.car_state(k)
            assert (a.x, a.y, a.speed) == pytest.approx((b.x, b.y, b.speed), abs=tol)
            assert math.remainder(a.yaw - b.yaw, math.tau) == pytest.approx(0.0, abs=tol)
    assert coasted[0] > 0
    for w in worlds:
        w.close()
