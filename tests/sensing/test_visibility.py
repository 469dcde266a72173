"""The camera's view frustum (racing.sensing.visibility) against geometry and pixels."""

from __future__ import annotations

import math

import numpy as np

from racing import make_env
from racing.drivers.pure_pursuit import pure_pursuit
from racing.sensing.camera_config import CameraConfig
from racing.sensing.visibility import box_in_view, in_view

CAM = CameraConfig(width=64, height=48)


def test_the_frustum_holds_what_is_ahead_and_not_what_is_beside_or_behind() -> None:
    # A car at the origin facing +y (yaw 90 degrees): "ahead" is +y, "left" is -x.
    yaw = math.pi / 2
    lens = CAM.mount_forward
    pts = np.array(
        [
            [0.0, 2.0, 0.0],  # 2 m ahead on the road: in view
            [0.0, -1.0, 0.0],  # behind
            [0.6, 0.0, 0.0],  # beside the car
            [0.0, 0.05, 0.0],  # on the road under the bumper, below the lower edge
            [0.0, 2.0, 5.0],  # far above the road ahead: above the upper edge
        ]
    )
    assert in_view(pts, 0.0, 0.0, yaw, CAM).tolist() == [True, False, False, False, False]
    # The horizontal edge: a point at 2 m on the optical plane's ground, just inside and
    # just outside half the field of view (the road point's depth is along the pitched axis).
    p = math.radians(CAM.pitch_deg)
    ground = np.array([2.0 - lens, -CAM.mount_height])  # ahead of the lens, up
    depth = ground[0] * math.cos(p) + ground[1] * math.sin(p)
    edge = depth * math.tan(CAM.fov_h / 2)
    inside = np.array([[-(edge - 0.01), 2.0, 0.0]])
    outside = np.array([[-(edge + 0.01), 2.0, 0.0]])
    assert in_view(inside, 0.0, 0.0, yaw, CAM).all()
    assert not in_view(outside, 0.0, 0.0, yaw, CAM).any()


def test_a_box_counts_as_seen_when_any_part_of_it_is() -> None:
    car = (0.0, 0.0, 0.0)  # facing +x
    size, height = (0.5, 0.4), 0.2
    assert box_in_view((2.0, 0.0, 0.0), size, height, car, CAM)
    assert not box_in_view((0.0, 0.55, 0.0), size, height, car, CAM)  # in the lane beside
    # Half of a box beside the image's edge still shows its other half.
    far_side = 2.0 * math.tan(CAM.fov_h / 2)
    assert box_in_view((2.0, far_side + 0.15, 0.0), size, height, car, CAM)


def test_the_frustum_agrees_with_the_fast_camera_pixels() -> None:
    """A box the frustum says is out of view changes no pixel when it is moved away;
    most boxes it says are in view do (the frustum ignores occlusion by other boxes)."""
    env = make_env(
        "object_avoidance",
        track="reinvent2018",
        observation="camera",
        camera={"width": 64, "height": 48},
        obstacles={"count": 3, "placement": "alternate", "randomize_each_episode": True},
    )
    env.reset(seed=1)
    core = env.unwrapped.core
    world, track = core.world, core.track
    obstacles = core.config.obstacles
    cfg = env.unwrapped.spec_options.camera_config()
    seen_and_in_view = missed = 0
    for t in range(150):
        st = world.car_state(0)
        deg, _ = pure_pursuit(track, st.x, st.y, st.yaw, speed=1.0, lateral=0.3 * np.sin(0.05 * t))
        *_, term, trunc, _ = env.step(np.array([deg / 30.0, -0.5], dtype=np.float32))
        if term or trunc:
            break
        if t % 5:
            continue
        st = world.car_state(0)
        image = core.camera_image(0)
        for b in range(len(world.box_ids)):
            pose = world.box_pose(b)
            view = box_in_view(pose, obstacles.size, obstacles.height, (st.x, st.y, st.yaw), cfg)
            world.move_box(b, -500.0, -500.0 - 3.0 * b, 0.0)
            seen = bool((core.camera_image(0) != image).any())
            world.move_box(b, *pose)
            assert view or not seen, f"box {b} shows in the image at step {t} but is out of view"
            seen_and_in_view += seen
            missed += view and not seen  # in the frustum but hidden (behind another box)
    env.close()
    assert seen_and_in_view >= 5  # the drive passed boxes in view
    assert missed <= seen_and_in_view / 3
