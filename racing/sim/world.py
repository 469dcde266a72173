"""The PyBullet world: road, borders, DeepRacer-sized cars, box obstacles, contacts.

One :class:`World` owns one PyBullet client in DIRECT mode (no GUI, no global
client), so any number of worlds can live in one process and two worlds fed the
same commands evolve identically.

Cars are rigid boxes the size of a DeepRacer (about 0.30 x 0.20 m). Each
physics sub-step, a car's commanded (steering, speed) is turned into a body
velocity by a kinematic bicycle model with an acceleration limit and a steering
rate limit; PyBullet then integrates the bodies and resolves contacts, so a car
that hits a box or another car is stopped or pushed by the physics, and the
contact is reported. Gravity is off and the cars are kept flat: the road is
flat, and rolling over is not a DeepRacer failure mode worth the sub-steps.

When no moving car can reach a box or another car within a control step (a
bounding-circle test), there is nothing for the contact solver to do: the cars
then coast, moved in Python by the same model and the same integration
PyBullet would apply, and PyBullet only receives their new poses. That is most
steps of a time trial, and it makes the physics a small part of a step.

The road, its borders and the centre line are visual-only meshes: cars never
collide with the road, only with each other and with obstacles, which keeps the
contact queries to the bodies that matter.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.sim.bullet import BulletClient, pybullet
from racing.sim.dynamics import CarConfig, CarState, clip_action, drivetrain_step
from racing.sim.quiet import quiet_native_output
from racing.sim.track import Track

# Colours (RGBA) chosen so that road, borders, centre line, boxes and cars stay
# distinguishable in a grayscale camera image as well as in colour. The renderer's
# flat shading draws side faces and the road mesh at 0.60-0.72 of their colour: the
# road is gray 45-54 and the ground 83, and the cars are dark (gray 17-22 on their
# sides), each of its own hue, so that no car matches the road it drives on
# (tests/sensing/test_camera_contrast.py checks a wider shading range, 0.60-0.95).
GROUND_RGBA = (0.22, 0.42, 0.20, 1.0)
ROAD_RGBA = (0.30, 0.30, 0.32, 1.0)
BORDER_RGBA = (0.95, 0.95, 0.95, 1.0)
CENTERLINE_RGBA = (0.95, 0.80, 0.10, 1.0)
BOX_RGBA = (0.95, 0.45, 0.05, 1.0)
CAR_COLORS = (
    (0.34, 0.03, 0.03, 1.0),  # red
    (0.05, 0.06, 0.55, 1.0),  # blue
    (0.03, 0.17, 0.05, 1.0),  # green
    (0.18, 0.12, 0.02, 1.0),  # olive
    (0.22, 0.03, 0.32, 1.0),  # purple
    (0.02, 0.16, 0.18, 1.0),  # teal
    (0.30, 0.03, 0.14, 1.0),  # crimson
    (0.26, 0.08, 0.00, 1.0),  # orange
)

# Heights of the stacked flat layers; far enough apart that the renderer's
# depth buffer keeps them in order at the camera's distances.
ROAD_Z = 0.0
BORDER_Z = 0.004
CENTERLINE_Z = 0.006
CONTACT_TOLERANCE = 1e-3  # metres: closer than this counts as touching
REACH_MARGIN = 0.05  # metres of slack in the "no body within reach" test


@dataclass(frozen=True)
class WorldConfig:
    """Simulation rates and sizes."""

    control_hz: float = 15.0
    physics_substeps: int = 4
    border_width: float = 0.05
    centerline_width: float = 0.03
    centerline_dash: float = 0.15
    car: CarConfig = field(default_factory=CarConfig)

    def __post_init__(self) -> None:
        if self.control_hz <= 0:
            raise RacingError(f"control_hz must be positive, got {self.control_hz}")
        if self.physics_substeps < 1:
            raise RacingError(f"physics_substeps must be >= 1, got {self.physics_substeps}")

    @property
    def control_dt(self) -> float:
        """Seconds between control commands."""
        return 1.0 / self.control_hz

    @property
    def physics_dt(self) -> float:
        """Seconds per physics substep (several substeps make one control step)."""
        return self.control_dt / self.physics_substeps


# PyBullet's createVisualShape keeps a reference to the Python lists it is given
# (they are never freed: ~200 kB a world on a DeepRacer track). Handing it the same
# list objects for the same mesh makes that a fixed cost per distinct mesh instead of
# a leak per world. Keyed by the mesh's bytes; bounded by the distinct tracks used.
_MESH_LISTS: dict[bytes, tuple[list[list[float]], list[int]]] = {}


def _mesh_lists(
    vertices: NDArray[np.float64], indices: list[int]
) -> tuple[list[list[float]], list[int]]:
    """The (vertices, indices) lists of a mesh, the same objects for the same mesh."""
    key = (
        np.ascontiguousarray(vertices, dtype=np.float64).tobytes()
        + np.asarray(indices, dtype=np.int64).tobytes()
    )
    lists = _MESH_LISTS.get(key)
    if lists is None:
        lists = _MESH_LISTS[key] = (vertices.tolist(), list(indices))
    return lists


class World:
    """A track, its cars and obstacles in one PyBullet DIRECT client."""

    def __init__(self, track: Track, config: WorldConfig | None = None) -> None:
        self.track = track
        self.config = config or WorldConfig()
        with quiet_native_output():  # every new client prints "argv[0]=" on stdout
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.client.setGravity(0.0, 0.0, 0.0)
        self.client.setTimeStep(self.config.physics_dt)
        self.client.setPhysicsEngineParameter(
            numSolverIterations=10, deterministicOverlappingPairs=1
        )
        self.car_ids: list[int] = []
        self.box_ids: list[int] = []
        self.box_sizes: list[tuple[float, float]] = []
        # Bumped whenever a box is added or moved (boxes are static): lets a camera keep
        # the box poses it read from PyBullet until they change.
        self.boxes_moved = 0
        self._cid = self.client._client
        self._parked: list[bool] = []
        self._car_speed: list[float] = []
        self._car_steer: list[float] = []
        self._cmd: list[tuple[float, float]] = []
        self._states: list[CarState] = []
        self._contacts: set[tuple[int, int]] = set()
        self._box_circles: list[tuple[float, float, float]] = []  # centre x, y, radius
        # Visual-only scene bodies by part ("ground", "road", "border", "centerline"),
        # so renderers and segmentation masks can tell the layers apart.
        self.scene_bodies: dict[str, list[int]] = {}
        self.ground_extent: tuple[NDArray[np.float64], NDArray[np.float64]] = (
            np.zeros(2),
            np.zeros(2),
        )
        self._build_scene()

    # ------------------------------------------------------------------ scene
    def _mesh_body(
        self, vertices: NDArray[np.float64], indices: list[int], rgba: tuple, part: str
    ) -> int:
        c = self.client
        verts, idx = _mesh_lists(vertices, indices)
        shape = c.createVisualShape(
            pybullet.GEOM_MESH,
            vertices=verts,
            indices=idx,
            rgbaColor=rgba,
            specularColor=(0.0, 0.0, 0.0),
        )
        body = c.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape)
        self.scene_bodies.setdefault(part, []).append(body)
        return body

    @staticmethod
    def _face_up(verts: NDArray[np.float64], idx: list[int]) -> list[int]:
        """Reorder each triangle counter-clockwise seen from above, so it faces up."""
        tri = np.asarray(idx, dtype=np.int64).reshape(-1, 3)
        p0, p1, p2 = verts[tri[:, 0], :2], verts[tri[:, 1], :2], verts[tri[:, 2], :2]
        cross = (p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p1[:, 1] - p0[:, 1]) * (
            p2[:, 0] - p0[:, 0]
        )
        flip = cross < 0
        tri[flip] = tri[flip][:, [0, 2, 1]]
        return [int(v) for v in tri.reshape(-1)]

    def _strip(self, left: NDArray, right: NDArray, z: float, rgba: tuple, part: str) -> None:
        """A triangle strip between two polylines, triangles facing up."""
        n = len(left)
        verts = np.zeros((2 * n, 3))
        verts[0::2, :2] = left
        verts[1::2, :2] = right
        verts[:, 2] = z
        idx: list[int] = []
        for i in range(n - 1):
            a, b, cc, d = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
            idx.extend([a, b, cc, b, d, cc])
        idx = self._face_up(verts, idx)
        # PyBullet's mesh visual shapes hold a bounded number of vertices; split long strips.
        max_pairs = 1000
        if n <= max_pairs:
            self._mesh_body(verts, idx, rgba, part)
            return
        for start in range(0, n - 1, max_pairs - 1):
            stop = min(start + max_pairs, n)
            self._strip(left[start:stop], right[start:stop], z, rgba, part)

    def _band(self, line: NDArray, half: float, z: float, rgba: tuple, part: str) -> None:
        """A band of width 2*half centred on a polyline (a painted line)."""
        tangent = np.gradient(line, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-12
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        self._strip(line + half * normal, line - half * normal, z, rgba, part)

    def _build_scene(self) -> None:
        c = self.client
        t = self.track
        lo = np.minimum(t.inner.min(0), t.outer.min(0)) - 3.0
        hi = np.maximum(t.inner.max(0), t.outer.max(0)) + 3.0
        center = (lo + hi) / 2
        half = (hi - lo) / 2
        ground = c.createVisualShape(
            pybullet.GEOM_BOX,
            halfExtents=[half[0], half[1], 0.001],
            rgbaColor=GROUND_RGBA,
            specularColor=(0.0, 0.0, 0.0),
        )
        ground_body = c.createMultiBody(
            baseMass=0.0,
            baseVisualShapeIndex=ground,
            basePosition=[center[0], center[1], ROAD_Z - 0.004],
        )
        self.scene_bodies["ground"] = [ground_body]
        self.ground_extent = (lo, hi)
        self._strip(t.inner, t.outer, ROAD_Z, ROAD_RGBA, "road")
        bw = self.config.border_width / 2
        self._band(t.inner, bw, BORDER_Z, BORDER_RGBA, "border")
        self._band(t.outer, bw, BORDER_Z, BORDER_RGBA, "border")
        # Dashed centre line: resample at the dash length, keep every other dash.
        dash = self.config.centerline_dash
        s = np.arange(0.0, t.length - dash, dash)
        xs, ys, _ = t.pose_at(s)
        pts = np.stack([xs, ys], axis=1)
        half = self.config.centerline_width / 2
        tangent = np.diff(pts, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-12
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
        verts: list[list[float]] = []
        idx: list[int] = []
        # All dashes in one mesh: one body instead of dozens keeps rendering cheap.
        for i in range(0, len(pts) - 1, 2):
            a, b, nrm = pts[i], pts[i + 1], normal[i] * half
            k = len(verts)
            for corner in (a + nrm, a - nrm, b + nrm, b - nrm):
                verts.append([float(corner[0]), float(corner[1]), CENTERLINE_Z])
            idx.extend([k, k + 1, k + 2, k + 1, k + 3, k + 2])
        if verts:
            self._mesh_body(
                np.asarray(verts),
                self._face_up(np.asarray(verts), idx),
                CENTERLINE_RGBA,
                "centerline",
            )

    # ------------------------------------------------------------------ bodies
    def add_car(self, x: float, y: float, yaw: float, color: tuple | None = None) -> int:
        """Add a car; returns its index (0, 1, ...)."""
        c = self.client
        car = self.config.car
        half = [car.length / 2, car.width / 2, car.height / 2]
        rgba = color or CAR_COLORS[len(self.car_ids) % len(CAR_COLORS)]
        col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        vis = c.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=rgba, specularColor=(0.0, 0.0, 0.0)
        )
        body = c.createMultiBody(
            baseMass=car.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=[x, y, car.height / 2],
            baseOrientation=c.getQuaternionFromEuler([0.0, 0.0, yaw]),
        )
        c.changeDynamics(
            body, -1, lateralFriction=0.0, restitution=0.0, linearDamping=0.0, angularDamping=0.0
        )
        self.car_ids.append(body)
        self._parked.append(False)
        self._car_speed.append(0.0)
        self._car_steer.append(0.0)
        self._cmd.append((0.0, car.min_speed))
        self._states.append(CarState(x, y, yaw, 0.0, 0.0, 0.0, 0.0, 0.0))
        return len(self.car_ids) - 1

    def add_box(
        self,
        x: float,
        y: float,
        yaw: float,
        size: tuple[float, float] = (0.4, 0.5),
        height: float = 0.3,
    ) -> int:
        """Add a static box obstacle (size = length along yaw, width); returns its index."""
        c = self.client
        half = [size[0] / 2, size[1] / 2, height / 2]
        col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        vis = c.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=BOX_RGBA, specularColor=(0.0, 0.0, 0.0)
        )
        body = c.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=[x, y, height / 2],
            baseOrientation=c.getQuaternionFromEuler([0.0, 0.0, yaw]),
        )
        self.box_ids.append(body)
        self.box_sizes.append(size)
        self.boxes_moved += 1
        self._box_circles.append((x, y, 0.5 * math.hypot(*size)))
        return len(self.box_ids) - 1

    def move_box(self, index: int, x: float, y: float, yaw: float) -> None:
        """Teleport a box to (x, y) facing ``yaw``, keeping its height (re-placed per episode)."""
        body = self.box_ids[index]
        z = self.client.getBasePositionAndOrientation(body)[0][2]
        self.client.resetBasePositionAndOrientation(
            body, [x, y, z], self.client.getQuaternionFromEuler([0.0, 0.0, yaw])
        )
        self._box_circles[index] = (x, y, self._box_circles[index][2])
        self.boxes_moved += 1

    def box_pose(self, index: int) -> tuple[float, float, float]:
        """The box's (x, y, yaw), read from PyBullet."""
        pos, orn = self.client.getBasePositionAndOrientation(self.box_ids[index])
        return pos[0], pos[1], self.client.getEulerFromQuaternion(orn)[2]

    def reset_car(self, index: int, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """Teleport a car to a pose, at rest (or at `speed`), wheels straight."""
        c = self.client
        body = self.car_ids[index]
        car = self.config.car
        c.resetBasePositionAndOrientation(
            body, [x, y, car.height / 2], c.getQuaternionFromEuler([0.0, 0.0, yaw])
        )
        c.resetBaseVelocity(
            body, [speed * math.cos(yaw), speed * math.sin(yaw), 0.0], [0.0, 0.0, 0.0]
        )
        self._car_speed[index] = speed
        self._car_steer[index] = 0.0
        self._cmd[index] = (0.0, max(speed, car.min_speed))
        self._states[index] = CarState(
            x, y, yaw, speed, 0.0, speed * math.cos(yaw), speed * math.sin(yaw), 0.0
        )
        self._contacts.clear()

    # ------------------------------------------------------------------ stepping
    def set_action(self, index: int, steering_deg: float, speed: float) -> tuple[float, float]:
        """Command a car; returns the command after DeepRacer's clipping."""
        cmd = clip_action(steering_deg, speed, self.config.car)
        self._cmd[index] = cmd
        return cmd

    def _drive(self, steer: float, speed: float, target: tuple[float, float]) -> tuple[float, ...]:
        """One drivetrain sub-step of a car (see :func:`~racing.sim.dynamics.drivetrain_step`)."""
        return drivetrain_step(steer, speed, target, self.config.car, self.config.physics_dt)

    def step(self) -> None:
        """Advance one control period (1/control_hz s) in physics sub-steps."""
        cid = self._cid
        # The raw module functions with an explicit client id: BulletClient's attribute
        # wrapper costs more than the physics step itself at these sizes.
        reset_velocity = pybullet.resetBaseVelocity
        get_pose = pybullet.getBasePositionAndOrientation
        contacts = pybullet.getContactPoints
        step_simulation = pybullet.stepSimulation
        self._contacts = set()
        moving = [i for i in range(len(self.car_ids)) if not self._parked[i]]
        if self._out_of_reach(moving):
            self._coast(moving)
            return
        yaws = [s.yaw for s in self._states]
        for _ in range(self.config.physics_substeps):
            for i in moving:
                steer, speed, yaw_rate = self._drive(
                    self._car_steer[i], self._car_speed[i], self._cmd[i]
                )
                self._car_steer[i] = steer
                self._car_speed[i] = speed
                yaw = yaws[i]
                reset_velocity(
                    self.car_ids[i],
                    (speed * math.cos(yaw), speed * math.sin(yaw), 0.0),
                    (0.0, 0.0, yaw_rate),
                    physicsClientId=cid,
                )
            step_simulation(physicsClientId=cid)
            for pt in contacts(physicsClientId=cid):
                # Bullet also reports near points within its breaking threshold (2 cm);
                # only bodies that actually touch count as a contact.
                if pt[8] > CONTACT_TOLERANCE:
                    continue
                a, b = pt[1], pt[2]
                self._contacts.add((min(a, b), max(a, b)))
            for i in moving:
                qx, qy, qz, qw = get_pose(self.car_ids[i], physicsClientId=cid)[1]
                yaws[i] = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        self._refresh_states()

    def _out_of_reach(self, moving: list[int]) -> bool:
        """Whether no moving car can touch a box or another car within this control step.

        Bounding circles, and a bound on how far each car can stray from straight
        motion at its current velocity ``v0``: over the step its velocity differs
        from ``v0`` by at most the speed change (``max_accel`` per second) plus the
        turn (current speed times the heading change at the highest yaw rate), so
        its path stays within ``drift`` of ``p0 + v0 t``. Two bodies closer than
        their radii plus ``|v0_i - v0_j| T`` plus their drifts might meet; farther
        apart they cannot, and the contact solver has nothing to do.
        """
        car = self.config.car
        k = self.config.physics_substeps
        dt = self.config.physics_dt
        period = self.config.control_dt
        max_dv = car.max_accel * dt
        tan_steer = math.tan(math.radians(car.max_steering_deg)) / car.wheelbase
        r_car = 0.5 * math.hypot(car.length, car.width)
        states = self._states
        vel: dict[int, tuple[float, float, float]] = {}
        for i in moving:
            st = states[i]
            speed = self._car_speed[i]
            top = min(car.max_speed, speed + k * max_dv)
            # Sum over sub-steps m = 1..k of (m dv + speed (m - 1) omega dt) dt.
            drift = dt * (max_dv * k * (k + 1) / 2 + speed * top * tan_steer * dt * k * (k - 1) / 2)
            vel[i] = (speed * math.cos(st.yaw), speed * math.sin(st.yaw), drift)
        for i in moving:
            xi, yi = states[i].x, states[i].y
            vxi, vyi, drift_i = vel[i]
            own = r_car + drift_i + REACH_MARGIN
            lim = own + math.hypot(vxi, vyi) * period
            for bx, by, rb in self._box_circles:
                gap = lim + rb
                if (xi - bx) ** 2 + (yi - by) ** 2 < gap * gap:
                    return False
            for j, other in enumerate(states):
                if j == i or (j < i and j in vel):
                    continue  # itself, or a moving pair already checked
                vxj, vyj, drift_j = vel.get(j, (0.0, 0.0, 0.0))
                gap = own + r_car + drift_j + math.hypot(vxi - vxj, vyi - vyj) * period
                if (xi - other.x) ** 2 + (yi - other.y) ** 2 < gap * gap:
                    return False
        return True

    def _coast(self, moving: list[int]) -> None:
        """:meth:`step` for cars out of everyone's reach: the bicycle model and the
        integration PyBullet would do (position += velocity dt, yaw += yaw rate dt, no
        forces act) in Python, then one pose update per car in PyBullet."""
        dt = self.config.physics_dt
        cid = self._cid
        z = self.config.car.height / 2
        reset_pose = pybullet.resetBasePositionAndOrientation
        reset_velocity = pybullet.resetBaseVelocity
        for i in moving:
            st = self._states[i]
            x, y, yaw = st.x, st.y, st.yaw
            steer, speed = self._car_steer[i], self._car_speed[i]
            vx = vy = yaw_rate = 0.0
            for _ in range(self.config.physics_substeps):
                steer, speed, yaw_rate = self._drive(steer, speed, self._cmd[i])
                vx, vy = speed * math.cos(yaw), speed * math.sin(yaw)
                x += vx * dt
                y += vy * dt
                yaw = math.remainder(yaw + yaw_rate * dt, math.tau)
            self._car_steer[i], self._car_speed[i] = steer, speed
            body = self.car_ids[i]
            half = 0.5 * yaw
            reset_pose(
                body, (x, y, z), (0.0, 0.0, math.sin(half), math.cos(half)), physicsClientId=cid
            )
            # The velocity PyBullet would hold, for a physics step that follows this one.
            reset_velocity(body, (vx, vy, 0.0), (0.0, 0.0, yaw_rate), physicsClientId=cid)
            self._states[i] = CarState(x, y, yaw, speed, steer, vx, vy, yaw_rate)

    def set_parked(self, index: int, parked: bool) -> None:
        """A parked car is not driven (it waits off the track, out of everyone's way)."""
        self._parked[index] = parked

    def _refresh_states(self) -> None:
        c = self.client
        car = self.config.car
        for i, body in enumerate(self.car_ids):
            pos, orn = c.getBasePositionAndOrientation(body)
            roll, pitch, yaw = c.getEulerFromQuaternion(orn)
            lin, ang = c.getBaseVelocity(body)
            if abs(roll) > 1e-4 or abs(pitch) > 1e-4 or abs(pos[2] - car.height / 2) > 1e-4:
                # A collision tipped or lifted the car: put it back flat on the road.
                c.resetBasePositionAndOrientation(
                    body,
                    [pos[0], pos[1], car.height / 2],
                    c.getQuaternionFromEuler([0.0, 0.0, yaw]),
                )
            forward = lin[0] * math.cos(yaw) + lin[1] * math.sin(yaw)
            if self.car_contacts(i):
                # The physics stopped or slowed the car: its drivetrain restarts from there.
                self._car_speed[i] = max(0.0, min(self._car_speed[i], forward))
            self._states[i] = CarState(
                x=pos[0],
                y=pos[1],
                yaw=yaw,
                speed=self._car_speed[i],
                steering_deg=self._car_steer[i],
                vx=lin[0],
                vy=lin[1],
                yaw_rate=ang[2],
            )

    # ------------------------------------------------------------------ queries
    def car_state(self, index: int) -> CarState:
        """The car's state as of the last step (cached, so reading it costs nothing)."""
        return self._states[index]

    @property
    def num_cars(self) -> int:
        """How many cars are in the world."""
        return len(self.car_ids)

    def car_contacts(self, index: int) -> set[int]:
        """Bodies the car touched during the last step (PyBullet body ids)."""
        body = self.car_ids[index]
        out: set[int] = set()
        for a, b in self._contacts:
            if a == body:
                out.add(b)
            elif b == body:
                out.add(a)
        return out

    def car_hit_box(self, index: int) -> bool:
        """Whether the car touched any box during the last step."""
        return bool(self.car_contacts(index) & set(self.box_ids))

    def car_hit_car(self, index: int) -> list[int]:
        """Indices of the other cars this car touched during the last step."""
        touched = self.car_contacts(index)
        return [j for j, body in enumerate(self.car_ids) if body in touched and j != index]

    def close(self) -> None:
        """Disconnect the PyBullet client; safe to call twice."""
        client = getattr(self, "client", None)
        if client is not None:
            with contextlib.suppress(pybullet.error):
                client.disconnect()
            self.client = None

    def __del__(self) -> None:
        self.close()
