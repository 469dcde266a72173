"""The race core shared by the Gymnasium and PettingZoo envs.

:class:`RaceCore` owns one :class:`~racing.sim.world.World` and advances every car
one control step at a time: it applies the commands, steps the physics, tracks
each car's lap progress, detects the DeepRacer episode-ending events, builds the
DeepRacer ``params`` dict and the reward-term vector of each car, and renders
cameras. The envs only translate between it and their APIs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.race.view import Driver, RaceView
from racing.rewards.params import SceneObject, objects_fields, race_fields, wrap_degrees
from racing.rewards.terms import RewardConfig, call_reward_function, compute_terms
from racing.sensing.camera_config import CameraConfig, CameraRenderer
from racing.sensing.cameras import make_camera
from racing.sensing.features import car_features
from racing.sim.obstacles import ObstacleConfig, box_poses
from racing.sim.track import PointProjection, Track
from racing.sim.world import World, WorldConfig

# Episode-ending rules, as in DeepRacer's simulator.
REVERSED_STEPS = 15  # progress fell for this many consecutive steps
IMMOBILISED_STEPS = 15  # the car moved less than IMMOBILISED_DISTANCE for this many steps
IMMOBILISED_DISTANCE = 0.002  # metres per step
PARKED_XY = (-1000.0, -1000.0)  # where finished cars wait, out of everyone's way
# With an off-track penalty (DeepRacer's evaluation), these events put the car back on
# the track instead of ending its episode; a crash still ends it.
RESET_EVENTS = ("offtrack", "reversed", "immobilised")

Command = tuple[float, float]


@dataclass
class CarTracker:
    """Lap bookkeeping and evaluation metrics of one car in one episode."""

    start_distance: float
    last_distance: float
    race_length: float
    travelled: float = 0.0
    best_travelled: float = 0.0
    steps: int = 0
    progress: float = 0.0
    race_finished: bool = False  # every lap of the race driven
    race_time: float | None = None  # seconds to the finish (DeepRacer's "lap_time" metric)
    lap_times: list[float] = field(default_factory=list)  # seconds of each lap completed
    lap_progress: float = 0.0  # percent of the current lap (DeepRacer's progress)
    reset_count: int = 0  # times put back on the track (off-track penalty mode)
    pause_steps: int = 0  # penalty steps left, held at reset_pose
    paused: bool = False  # this step was a penalty step
    reset_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    previous_travelled: float = 0.0  # travelled at the step before, where a reset returns to
    offtrack_count: int = 0
    crash_count: int = 0
    reverse_steps: int = 0
    still_steps: int = 0
    last_xy: tuple[float, float] = (0.0, 0.0)
    active: bool = True
    grid_offset: float = 0.0  # start position relative to car 0's, metres along the track
    command: Command = (0.0, 0.1)
    previous_steering: float = 0.0  # the step before's commanded steering, degrees
    # Where the car left the race (as a reward's object), once it has.
    exit_object: SceneObject | None = None
    events: dict[str, bool] = field(default_factory=dict)


@dataclass(frozen=True)
class CoreConfig:
    """What a race is: track, cars, sensors, limits."""

    num_cars: int = 1
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig | None = None
    laps: int = 1
    max_steps: int = 1000
    random_start: bool = True
    grid_spacing: float = 0.6
    # Grid slot of each car (0 = the front), a permutation; None: car i in slot i.
    start_slots: tuple[int, ...] | None = None
    obstacles: ObstacleConfig | None = None
    # None: off-track, reversed and immobilised end the car's episode (training). Seconds:
    # DeepRacer's evaluation rule, the car is put back on the centre line where it was
    # the step before and held there this long, and the reset is counted.
    offtrack_penalty: float | None = None

    def __post_init__(self) -> None:
        if self.num_cars < 1:
            raise RacingError(f"num_cars must be >= 1, got {self.num_cars}")
        if self.laps < 1:
            raise RacingError(f"laps must be >= 1, got {self.laps}")
        if self.max_steps < 1:
            raise RacingError(f"max_steps must be >= 1, got {self.max_steps}")
        if self.offtrack_penalty is not None and not (
            math.isfinite(self.offtrack_penalty) and self.offtrack_penalty >= 0
        ):
            raise RacingError(
                f"offtrack_penalty must be None or seconds >= 0, got {self.offtrack_penalty}"
            )
        if self.start_slots is not None and sorted(self.start_slots) != list(range(self.num_cars)):
            raise RacingError(
                f"start_slots must order all {self.num_cars} cars (a permutation of "
                f"0..{self.num_cars - 1}), got {list(self.start_slots)}"
            )


class RaceCore:
    """A race on one track with cars, boxes and (optional) bot controllers.

    ``bots`` maps car indices to bots (fixed policies) that drive those cars;
    the other cars are driven by the commands passed to :meth:`step`.
    """

    def __init__(
        self,
        track: Track,
        config: CoreConfig,
        rewards: list[RewardConfig],
        bots: dict[int, Driver] | None = None,
    ) -> None:
        if len(rewards) != config.num_cars:
            raise RacingError(
                f"need one RewardConfig per car ({config.num_cars}), got {len(rewards)}"
            )
        self.track = track
        self.config = config
        self.rewards = rewards
        self.world = World(track, config.world)
        for i in range(config.num_cars):
            self.world.add_car(*PARKED_XY, 0.0)
            self.world.reset_car(i, PARKED_XY[0] + 2.0 * i, PARKED_XY[1], 0.0)
        self.camera: CameraRenderer | None = (
            make_camera(config.camera, self.world) if config.camera else None
        )
        self.bots: dict[int, Driver] = dict(bots or {})
        self.view = RaceView(self)
        if any(not 0 <= i < config.num_cars for i in self.bots):
            raise RacingError(
                f"bot car indices must be within [0, {config.num_cars}), got {sorted(self.bots)}"
            )
        obstacles = config.obstacles
        self._box_count = obstacles.num_boxes if obstacles else 0
        for k in range(self._box_count):
            assert obstacles is not None
            self.world.add_box(
                PARKED_XY[0] - 5.0 - 2.0 * k, PARKED_XY[1], 0.0, obstacles.size, obstacles.height
            )
        self._boxes_placed = False
        self.trackers: list[CarTracker] = []
        self.params: list[dict[str, Any]] = []
        self.terms: list[dict[str, float]] = []
        self.reward: list[float] = []
        self.step_count = 0
        self._waypoints = [(float(x), float(y)) for x, y in track.waypoints]
        self._race_order: list[int] = []
        # Per-step caches: one projection and one feature vector per car and step.
        self._proj: list[PointProjection | None] = []
        self._features_cache: dict[int, NDArray[np.float32]] = {}
        self._box_objects: list[SceneObject] = []

    # ------------------------------------------------------------------ episode
    def reset(self, rng: np.random.Generator, poses: NDArray[np.float64] | None = None) -> None:
        """Place every car (sampled start poses, or `poses` (n, 3)) and clear the trackers."""
        n = self.config.num_cars
        if poses is None:
            poses = self.track.sample_start_poses(
                rng, n, randomize=self.config.random_start, spacing=self.config.grid_spacing
            )
            if self.config.start_slots is not None:
                poses = poses[list(self.config.start_slots)]
        poses = np.asarray(poses, dtype=np.float64).reshape(n, 3)
        if not self.track.closed:
            poses = self._clear_of_open_ends(poses)
        self._features_cache.clear()
        self._place_boxes(rng, poses)
        for bot in self.bots.values():
            bot.reset(rng, self.config.world.control_hz)
        self.trackers = []
        ref = float(self.track.project(poses[0, :2]).projection_distance)
        for i, (x, y, yaw) in enumerate(poses):
            self.world.reset_car(i, float(x), float(y), float(yaw))
            self.world.set_parked(i, False)
            dist = float(self.track.project(np.array([x, y])).projection_distance)
            if self.track.closed:
                race_length = self.config.laps * self.track.length
            else:
                # The finish line sits where the car's nose reaches the end of the road.
                end = self.track.length - self.config.world.car.length / 2 - 0.05
                race_length = max(end - dist, 1e-6)
            # Cars on a starting grid begin behind car 0: unwrap their start relative to it,
            # so race order and gaps are right from the first step.
            offset = dist - ref
            if self.track.closed:
                offset = (
                    offset + self.track.length / 2
                ) % self.track.length - self.track.length / 2
            self.trackers.append(
                CarTracker(
                    dist, dist, race_length, last_xy=(float(x), float(y)), grid_offset=offset
                )
            )
        self.step_count = 0
        self._proj = [None] * n
        self._race_order = self._order()
        self._update_observables(
            lap_flags=[False] * n, progress_deltas=[0.0] * n, overtakes=[0] * n
        )

    def _place_boxes(self, rng: np.random.Generator, poses: NDArray[np.float64]) -> None:
        cfg = self.config.obstacles
        if cfg is None or self._box_count == 0:
            return
        if self._boxes_placed and not (cfg.randomize_each_episode and cfg.placement != "explicit"):
            return
        starts = np.atleast_1d(self.track.project(poses[:, :2]).projection_distance)
        for k, (x, y, yaw) in enumerate(box_poses(self.track, cfg, rng, keep_clear=list(starts))):
            self.world.move_box(k, float(x), float(y), float(yaw))
        self._boxes_placed = True
        self._refresh_box_objects()

    def _clear_of_open_ends(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """On an open track, move cars whose rear wheels would hang over the start line forward."""
        margin = self.config.world.car.length / 2 + 0.05
        proj = self.track.project(poses[:, :2])
        dist = np.atleast_1d(proj.projection_distance)
        short = dist < margin
        if not np.any(short):
            return poses
        lateral = np.atleast_1d(proj.lateral)
        x, y, yaw = self.track.pose_at(np.where(short, margin + (dist - dist.min()), dist), lateral)
        out = poses.copy()
        out[short] = np.stack([x, y, yaw], axis=1)[short]
        return out

    def step(self, commands: dict[int, Command]) -> None:
        """One control step. `commands` holds (steering deg, speed m/s) for externally driven
        cars; cars with a controller drive themselves; finished cars stay parked."""
        n = self.config.num_cars
        for i in range(n):
            tr = self.trackers[i]
            if not tr.active or tr.pause_steps > 0:
                continue
            cmd = self.bots[i](self.view, i) if i in self.bots else commands.get(i, tr.command)
            tr.previous_steering = tr.command[0]
            tr.command = self.world.set_action(i, *cmd)
        self.world.step()
        self.step_count += 1
        self._features_cache.clear()
        self._proj = [None] * n
        lap_flags = [False] * n
        deltas = [0.0] * n
        closed, length = self.track.closed, self.track.length
        for i in range(n):
            tr = self.trackers[i]
            tr.paused = False
            if not tr.active:
                continue
            if tr.pause_steps > 0:
                self._hold(i)
                continue
            tr.previous_travelled = tr.travelled
            st = self.world.car_state(i)
            proj = self.track.project_point(st.x, st.y)
            self._proj[i] = proj
            dist = proj.projection_distance
            delta = dist - tr.last_distance
            if closed:
                delta = (delta + length / 2) % length - length / 2
            tr.last_distance = dist
            tr.travelled += delta
            tr.best_travelled = max(tr.best_travelled, tr.travelled)
            tr.steps += 1
            new_progress = min(max(100.0 * tr.travelled / tr.race_length, 0.0), 100.0)
            deltas[i] = new_progress - tr.progress
            tr.reverse_steps = tr.reverse_steps + 1 if delta < 0 else 0
            moved = math.hypot(st.x - tr.last_xy[0], st.y - tr.last_xy[1])
            tr.still_steps = tr.still_steps + 1 if moved < IMMOBILISED_DISTANCE else 0
            tr.last_xy = (st.x, st.y)
            tr.progress = new_progress
            lap_flags[i] = self._count_laps(tr)
            if not tr.race_finished and tr.travelled >= tr.race_length:
                tr.race_finished = True
                tr.race_time = tr.steps * self.config.world.control_dt
                lap_flags[i] = True
        order = self._order()
        overtakes = self._overtakes(self._race_order, order)
        self._race_order = order
        self._update_observables(lap_flags, deltas, overtakes)

    def _count_laps(self, tr: CarTracker) -> bool:
        """Record the laps completed on a loop (their times) and the progress of the
        current lap; whether a lap was completed this step."""
        if not self.track.closed:
            tr.lap_progress = tr.progress
            return False
        length, laps = self.track.length, self.config.laps
        done = False
        while len(tr.lap_times) < laps and tr.travelled >= (len(tr.lap_times) + 1) * length:
            tr.lap_times.append(tr.steps * self.config.world.control_dt - sum(tr.lap_times))
            done = True
        if done or laps == 1:
            # The step a lap ends reads 100, as DeepRacer's (rewards test progress == 100).
            tr.lap_progress = 100.0 if done else tr.progress
        else:
            lap_start = len(tr.lap_times) * length
            tr.lap_progress = min(max(100.0 * (tr.travelled - lap_start) / length, 0.0), 100.0)
        return done

    def _hold(self, index: int) -> None:
        """A penalty step: the car stays at its reset pose; time and steps run on."""
        tr = self.trackers[index]
        tr.pause_steps -= 1
        tr.paused = True
        tr.steps += 1
        self.world.reset_car(index, *tr.reset_pose)
        tr.last_xy = tr.reset_pose[:2]
        tr.reverse_steps = tr.still_steps = 0

    def _resettable(self) -> tuple[str, ...]:
        return RESET_EVENTS if self.config.offtrack_penalty is not None else ()

    def _reset_to_track(self, index: int) -> None:
        """DeepRacer's evaluation reset: back on the centre line where the car was the step
        before (the off-track pose may lie nearer another part of the track), held for the
        penalty."""
        tr = self.trackers[index]
        track = self.track
        travelled = tr.previous_travelled
        dist = tr.start_distance + travelled
        dist = dist % track.length if track.closed else min(max(dist, 0.0), track.length)
        x, y, yaw = (float(v[0]) for v in track.pose_at(np.array([dist])))
        tr.reset_pose = (x, y, yaw)
        self.world.reset_car(index, x, y, yaw)
        tr.travelled = travelled
        tr.last_distance = float(track.project_point(x, y).projection_distance)
        tr.progress = min(max(100.0 * travelled / tr.race_length, 0.0), 100.0)
        self._count_laps(tr)  # the lap's progress back where the car was
        tr.last_xy = (x, y)
        tr.reverse_steps = tr.still_steps = 0
        tr.reset_count += 1
        assert self.config.offtrack_penalty is not None
        tr.pause_steps = round(self.config.offtrack_penalty * self.config.world.control_hz)
        self._proj[index] = None
        self._features_cache.pop(index, None)

    def retire_fallen_bots(self) -> None:
        """Take bots that crashed or left the road out of the race (they race on after a lap)."""
        keep = ("lap_complete", *self._resettable())
        for i in self.bots:
            tr = self.trackers[i]
            if tr.active and any(v for k, v in tr.events.items() if k not in keep):
                self.park(i)

    def park(self, index: int) -> None:
        """Take a finished car off the track so it cannot block the others."""
        tracker = self.trackers[index]
        if tracker.active:
            tracker.exit_object = replace(self._car_object(index), speed=0.0, racing=False)
        tracker.active = False
        self.world.reset_car(index, PARKED_XY[0] + 2.0 * index, PARKED_XY[1], 0.0)
        self.world.set_parked(index, True)
        self._features_cache.pop(index, None)
        if index < len(self._proj):
            self._proj[index] = None

    # ------------------------------------------------------------------ race order
    def _order(self) -> list[int]:
        """Active car indices, leader first (by distance travelled)."""
        active = [i for i, t in enumerate(self.trackers) if t.active]
        return sorted(active, key=lambda i: (-self.race_position_m(i), i))

    def race_position_m(self, index: int) -> float:
        """Unwrapped distance along the track since the start, relative to car 0's start."""
        tr = self.trackers[index]
        return tr.grid_offset + tr.travelled

    @staticmethod
    def _overtakes(before: list[int], after: list[int]) -> list[int]:
        """Per car: cars passed minus cars that passed it between two orders."""
        pos_b = {c: k for k, c in enumerate(before)}
        pos_a = {c: k for k, c in enumerate(after)}
        common = [c for c in after if c in pos_b]
        n = max(list(pos_b) + list(pos_a) + [-1]) + 1
        out = [0] * n
        for a in common:
            for b in common:
                if a != b and pos_b[a] > pos_b[b] and pos_a[a] < pos_a[b]:
                    out[a] += 1
                    out[b] -= 1
        return out

    def race_position(self, index: int) -> int:
        """1-based position among all cars (finished cars keep their distance)."""
        key = [(-self.race_position_m(i), i) for i in range(len(self.trackers))]
        mine = key[index]
        return 1 + sum(1 for k in key if k < mine)

    # ------------------------------------------------------------------ observables
    def scene_objects(self, ego: int, include_departed: bool = False) -> list[SceneObject]:
        """Boxes, then the other cars still racing, with their track projections.

        ``include_departed``: cars that left the race stay in their slots, where they
        left (DeepRacer's objects lists keep them, so a reward's indices stay valid).
        """
        objs = list(self._box_objects)
        for j in range(self.config.num_cars):
            if j == ego:
                continue
            tr = self.trackers[j]
            if tr.active:
                objs.append(self._car_object(j))
            elif include_departed and tr.exit_object is not None:
                objs.append(tr.exit_object)
        return objs

    def _car_object(self, index: int) -> SceneObject:
        st = self.world.car_state(index)
        proj = self._projection(index)
        return SceneObject(
            st.x,
            st.y,
            math.degrees(st.yaw),
            st.speed,
            "car",
            proj.projection_distance,
            proj.is_left_of_center,
            proj.distance_from_center,
        )

    def projection(self, index: int) -> PointProjection:
        """The car's track projection this step (computed once per step)."""
        return self._projection(index)

    def _projection(self, index: int) -> PointProjection:
        """The car's track projection this step (computed once)."""
        proj = self._proj[index]
        if proj is None:
            st = self.world.car_state(index)
            proj = self._proj[index] = self.track.project_point(st.x, st.y)
        return proj

    def _refresh_box_objects(self) -> None:
        """Boxes are static: their DeepRacer object fields are computed once per placement."""
        self._box_objects = []
        for b in range(len(self.world.box_ids)):
            x, y, yaw = self.world.box_pose(b)
            proj = self.track.project(np.array([x, y]))
            self._box_objects.append(
                SceneObject(
                    x,
                    y,
                    math.degrees(yaw),
                    0.0,
                    "box",
                    float(proj.projection_distance),
                    bool(proj.is_left_of_center),
                    float(proj.distance_from_center),
                )
            )

    def _update_observables(
        self, lap_flags: list[bool], progress_deltas: list[float], overtakes: list[int]
    ) -> None:
        n = self.config.num_cars
        car = self.config.world.car
        fov = self.config.camera.fov_h if self.config.camera else 1.13
        track = self.track
        self.params = []
        self.terms = []
        self.reward = []
        overtakes = overtakes + [0] * (n - len(overtakes))
        for i in range(n):
            tr = self.trackers[i]
            st = self.world.car_state(i)
            proj = self._projection(i)
            wheels_on = track.wheels_on_track(st.x, st.y, st.yaw, car.length, car.width)
            objects = self.scene_objects(i, include_departed=True)
            obj = objects_fields(
                track.length,
                track.closed,
                st.x,
                st.y,
                st.yaw,
                proj.projection_distance,
                objects,
                fov,
            )
            judging = tr.active and not tr.paused  # penalty steps are not judged (DeepRacer)
            crashed = bool(self.world.car_contacts(i)) if judging else False
            offtrack = (True not in wheels_on) if judging else False
            params: dict[str, Any] = {
                "all_wheels_on_track": False not in wheels_on,
                "x": st.x,
                "y": st.y,
                "heading": wrap_degrees(math.degrees(st.yaw)),
                "distance_from_center": proj.distance_from_center,
                "projection_distance": proj.projection_distance,
                "progress": tr.lap_progress,
                "steps": tr.steps,
                "speed": float(tr.command[1]),
                "steering_angle": float(tr.command[0]),
                "track_width": proj.track_width,
                "track_length": float(track.length),
                "waypoints": self._waypoints,
                "closest_waypoints": list(proj.closest_waypoints),
                "is_left_of_center": proj.is_left_of_center,
                "is_reversed": track.is_reversed,
                **obj,
                "is_crashed": crashed,
                "is_offtrack": offtrack,
                # DeepRacer's is its simulator clock; here the race's simulated seconds,
                # so a reset with the same seed repeats it (differences agree).
                "sim_time": self.step_count * self.config.world.control_dt,
            }
            if n > 1:
                params.update(self._race_params(i))
            if tr.active and tr.steps > 0:
                tr.offtrack_count += int(offtrack)
                tr.crash_count += int(crashed)
            reward = self.rewards[i]
            # DeepRacer judges an action after taking it, so a reward function first runs
            # at steps = 1; the pose at reset (steps = 0) is never judged.
            judged = tr.steps > 0 and not tr.paused
            fval = (
                call_reward_function(reward.function, params)
                if reward.function is not None and judged
                else 0.0
            )
            nearest = min(
                (math.hypot(o.x - st.x, o.y - st.y) for o in objects if o.racing), default=None
            )
            heading_err = st.yaw - math.radians(proj.heading)
            terms = compute_terms(
                params,
                progress_delta=progress_deltas[i],
                max_speed=car.max_speed,
                heading_error_rad=heading_err,
                lap_completed=lap_flags[i],
                overtakes=overtakes[i],
                nearest_object_distance=nearest,
                function_value=fval,
                steering_change_deg=abs(tr.command[0] - tr.previous_steering),
                max_steering_deg=car.max_steering_deg,
            )
            if tr.paused:  # DeepRacer's reward while a car serves its penalty is zero
                terms = dict.fromkeys(terms, 0.0)
            tr.events = {
                "lap_complete": tr.race_finished,
                "offtrack": offtrack,
                "crashed": crashed,
                "reversed": tr.reverse_steps >= REVERSED_STEPS,
                "immobilised": tr.still_steps >= IMMOBILISED_STEPS,
            }
            self.params.append(params)
            self.terms.append(terms)
            self.reward.append(reward.combine(terms))
        # Evaluation resets happen after every car's params are built, so all see one world.
        resettable = self._resettable()
        for i, tr in enumerate(self.trackers):
            ev = tr.events
            if (
                tr.active
                and tr.steps > 0
                and not ev["lap_complete"]
                and any(ev[k] for k in resettable)
            ):
                self._reset_to_track(i)

    def _race_params(self, ego: int) -> dict[str, Any]:
        others = [j for j in range(self.config.num_cars) if j != ego and self.trackers[j].active]
        me = self.world.car_state(ego)
        states = [self.world.car_state(j) for j in others]
        gaps = [self.race_position_m(j) - self.race_position_m(ego) for j in others]
        return race_fields(me, states, gaps, self.race_position(ego), self.config.num_cars, others)

    def terminated(self, index: int) -> bool:
        """Whether the car's episode ends now (lap, off-track, crash, reversed, immobilised;
        with an off-track penalty only a lap or a crash)."""
        resettable = self._resettable()
        return any(v for k, v in self.trackers[index].events.items() if k not in resettable)

    def truncated(self) -> bool:
        """Whether the race has reached its step limit (the same for every car)."""
        return self.step_count >= self.config.max_steps

    def features(self, index: int) -> NDArray[np.float32]:
        """The car's privileged feature vector (a copy; computed once per step)."""
        cached = self._features_cache.get(index)
        if cached is None:
            st = self.world.car_state(index)
            proj = self._proj[index] if index < len(self._proj) else None
            cached = car_features(self.track, st, self.config.world.car.max_speed, proj)
            self._features_cache[index] = cached
        return cached.copy()

    def camera_image(self, index: int) -> NDArray[np.uint8]:
        """The car's camera view now; raises when the race was built without a camera."""
        if self.camera is None:
            raise RuntimeError("this race has no camera configured")
        return self.camera.render(self.world, index)

    def metrics(self, index: int) -> dict[str, Any]:
        """DeepRacer's evaluation metrics for one car, so far in this episode."""
        tr = self.trackers[index]
        return {
            "completion_pct": tr.progress,
            "lap_time": tr.race_time,
            "offtrack_count": tr.offtrack_count,
            "crash_count": tr.crash_count,
            "position": self.race_position(index),
            "steps": tr.steps,
            "episode_status": next(
                (k for k, v in tr.events.items() if v), "pause" if tr.paused else "in_progress"
            ),
            "reset_count": tr.reset_count,
            "pause_duration": tr.pause_steps * self.config.world.control_dt,
            "laps_completed": len(tr.lap_times),
            "lap_times": list(tr.lap_times),
        }

    def close(self) -> None:
        """Disconnect the physics world."""
        self.world.close()
