"""A fast on-car camera that draws the same picture as PyBullet's TinyRenderer.

The road is flat and the camera is rigidly mounted at a fixed height and pitch,
so every pixel's ray is fixed in the car's frame. The flat layers of the scene
(ground and road at z=0, white borders at z=0.004, the dashed centre line at
z=0.006) are therefore each a plane-to-image homography of a top-down texture
that is rasterised once per track. Per lens and frame there are two
``cv2.warpPerspective`` calls: a 4-channel texture at the border height (what
z=0 shows, border coverage, paint colour) and the centre-line coverage at its
own height; the exact heights matter, since the parallax between layers a few
millimetres apart moves thin lines by a good part of their width. Boxes and
cars are drawn on top by ray casting: each pixel's ray is intersected with the
faces that look at the lens, in front of the near plane, nearest first, with
TinyRenderer's flat shading (the compiled loops are in :mod:`racing.sensing.raster`).

Matching TinyRenderer (PyBullet's ``examples/TinyRenderer``), facts that the
pictures depend on:

* Sampling: a triangle covers pixel column ``i`` when the screen point
  ``x = i`` (not ``i + 0.5``) lies inside it, with ``x = (ndc_x + 1) W / 2``;
  rows likewise, and the image rows are flipped (row 0 is the top).
* Shading: ``int(0.6 c + (0.35 max(0, n.l) + 0.05 s) c)`` per channel, with
  ``c = int(255 rgba)``, ``l`` the normalised light direction in world
  coordinates, and a specular term ``s = max(0, r_z)^2`` (``r`` the light
  reflected about the normal) that is non-zero only on upward faces.
* Normals: boxes (obstacles, cars, the ground slab) have true face normals. The
  road, border and centre-line meshes are created from bare vertices, and
  PyBullet gives such a mesh vertex normals equal to the normalised vertex
  positions; those lie in the plane z≈0, so a flat layer is shaded by the
  azimuth of the point about the world origin: ``0.6 + 0.35 max(0, (l_x x +
  l_y y) / r)``. The layer colours here follow that.
* Depth: pixels nearer than the near plane or beyond the far plane are dropped,
  except on triangles that cross the near plane (TinyRenderer clips those and
  skips the far test): the huge ground slab crosses it (unless the lens is at
  the slab's very edge looking in, which is not modelled), so the ground
  reaches the horizon while the road ends at the far plane. The paint, 4-6 mm
  above the road, hides the lowest strip of a body standing at its edge.
* Background: white.

Agreement over 240 poses on every shipped track with bodies in view
(``benchmarks/compare_renderers.py``): class-mask IoU about 0.996 road, 0.98
border+centre line, 0.9997 bodies; mean absolute grayscale difference about 0.3.

Thin painted lines are kept exact to a fraction of a texel by storing their
area coverage at 1 cm per texel (rasterised at 1.25 mm and area-averaged),
sampling it bilinearly and thresholding at one half, which recovers straight
edges to about a tenth of a texel.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.sensing.raster import MODE_GRAY, MODE_LABEL, MODE_RGB, compose_gray, draw_boxes
from racing.sim.world import (
    BORDER_RGBA,
    BORDER_Z,
    CENTERLINE_RGBA,
    CENTERLINE_Z,
    GROUND_RGBA,
    ROAD_RGBA,
    ROAD_Z,
    World,
)

if TYPE_CHECKING:
    from racing.sensing.camera_config import CameraConfig

__all__ = [
    "CLASS_BORDER",
    "CLASS_CENTERLINE",
    "CLASS_GROUND",
    "CLASS_OBJECT",
    "CLASS_ROAD",
    "CLASS_SKY",
    "FastCamera",
    "face_intensity",
    "shade_rgb",
    "true_classes",
]

LIGHT_DIRECTION = (0.3, 0.2, 1.0)  # as passed to getCameraImage by BulletCamera
AMBIENT, DIFFUSE, SPECULAR = 0.6, 0.35, 0.05  # TinyRenderer's default coefficients
SPECULAR_EXPONENT = 2.0  # TinyRenderer's value for untextured models
GROUND_TOP_Z = ROAD_Z - 0.003  # top of the ground slab (centre -0.004, half height 0.001)
SKY_VALUE = 255

# Class ids of the label images (render_labels): what each pixel shows.
CLASS_SKY, CLASS_GROUND, CLASS_ROAD, CLASS_BORDER, CLASS_CENTERLINE, CLASS_OBJECT = range(6)
#: The class of each part of the scene (``World.scene_bodies``' keys).
SCENE_CLASSES = {
    "ground": CLASS_GROUND,
    "road": CLASS_ROAD,
    "border": CLASS_BORDER,
    "centerline": CLASS_CENTERLINE,
}


def true_classes(world: World, seg: NDArray[np.int64]) -> NDArray[np.uint8]:
    """Each pixel's class from PyBullet's segmentation buffer of the same view (the
    body each pixel shows; ``BulletCamera.capture``): the ground truth that
    :meth:`FastCamera.render_labels` is measured against. Boxes and cars are objects;
    a pixel that shows no body is sky."""
    labels = np.full(seg.shape, CLASS_SKY, dtype=np.uint8)
    for part, ids in world.scene_bodies.items():
        labels[np.isin(seg, ids)] = SCENE_CLASSES[part]
    labels[np.isin(seg, [*world.box_ids, *world.car_ids])] = CLASS_OBJECT
    return labels


_TEXEL = 0.01  # metres per texel of the coverage textures
_SUPERSAMPLE = 8  # rasterisation sub-texels per texel side (edges to about 1 mm)
#: The largest flat-layer texture (texels): ~40 x 40 m of ground, above every
#: DeepRacer track (the largest spans ~25 m).
MAX_TEXELS = 16_000_000
_SHADE_TEXEL = 0.04  # metres per texel of the (smooth) paint-colour texture


def _light() -> NDArray[np.float64]:
    light = np.asarray(LIGHT_DIRECTION, dtype=np.float64)
    return light / np.linalg.norm(light)


_LIGHT_UNIT = tuple(float(v) for v in _light())
_LIGHT_ARRAY = np.array(_LIGHT_UNIT)
_SHADING = np.array((AMBIENT, DIFFUSE, SPECULAR, SPECULAR_EXPONENT))
_PAINT_TOP = (BORDER_Z + CENTERLINE_Z) / 2  # bodies' strips below this hide behind paint
_MODE_CODES = {"gray": MODE_GRAY, "rgb": MODE_RGB, "label": MODE_LABEL}


def face_intensity(normal: NDArray[np.float64] | tuple[float, float, float]) -> float:
    """TinyRenderer's light intensity of a flat face with a true (unit) normal."""
    lx, ly, lz = _LIGHT_UNIT
    nx, ny, nz = normal
    n_dot_l = nx * lx + ny * ly + nz * lz
    reflect_z = 2.0 * n_dot_l * nz - lz
    specular = max(0.0, reflect_z) ** SPECULAR_EXPONENT
    return AMBIENT + DIFFUSE * max(0.0, n_dot_l) + SPECULAR * specular


def shade_rgb(rgba: tuple[float, ...], intensity: float | NDArray[np.float64]) -> NDArray[np.uint8]:
    """RGB that TinyRenderer writes for a colour at an intensity (its two truncations)."""
    base = np.floor(255.0 * np.asarray(rgba[:3], dtype=np.float32).astype(np.float64))
    inten = np.asarray(intensity, dtype=np.float64)[..., None]
    return np.clip(np.floor(base * inten + 1e-9), 0, 255).astype(np.uint8)


def _base_rgb(rgba: tuple[float, ...]) -> tuple[int, int, int]:
    """TinyRenderer's first truncation: the white texel times the colour, as uint8."""
    r, g, b = (math.floor(float(np.float32(255.0) * np.float32(v))) for v in rgba[:3])
    return r, g, b


def _gray(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """cv2's RGB->gray of an (..., 3) array of colours (exactly as on an image)."""
    flat = np.ascontiguousarray(rgb.reshape(-1, 1, 3))
    return cv2.cvtColor(flat, cv2.COLOR_RGB2GRAY).reshape(rgb.shape[:-1])


def _mesh_intensity(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Intensity of the flat meshes at world points (normals = normalised positions)."""
    light = _light()
    r = np.hypot(x, y)
    cos_term = (light[0] * x + light[1] * y) / np.maximum(r, 1e-9)
    return AMBIENT + DIFFUSE * np.maximum(0.0, cos_term)


# ---------------------------------------------------------------------- scene textures
@dataclass(frozen=True)
class _Textures:
    """Top-down rasters of one track's flat layers (shared by all cameras on it).

    ``road_cov``, ``border`` and ``centerline`` are area coverages (0..255) on a
    1 cm grid; the coloured textures are built from them per output mode.
    """

    origin: tuple[float, float]  # world (x, y) of texel (0, 0)'s lower-left corner
    road_cov: NDArray[np.uint8]  # z=0 road coverage
    border: NDArray[np.uint8]  # z=BORDER_Z coverage
    centerline: NDArray[np.uint8]  # z=CENTERLINE_Z coverage
    paint_is_centre: NDArray[np.bool_]  # coarse grid: the nearest paint is the centre line
    coarse_intensity: NDArray[np.float64]  # coarse grid: mesh shading intensity
    modes: dict[str, _ModeTextures] = field(default_factory=dict)  # built on first use


def _band_quads(line: NDArray[np.float64], half: float) -> list[NDArray[np.float64]]:
    """Triangles of a painted band, exactly as World._band builds them."""
    tangent = np.gradient(line, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-12
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    return _strip_triangles(line + half * normal, line - half * normal)


def _strip_triangles(left: NDArray[np.float64], right: NDArray[np.float64]) -> list[NDArray]:
    tris = []
    for i in range(len(left) - 1):
        a, b, c, d = left[i], right[i], left[i + 1], right[i + 1]
        tris.append(np.stack([a, b, c]))
        tris.append(np.stack([b, d, c]))
    return tris


def _dash_quads(world: World) -> list[NDArray[np.float64]]:
    """Centre-line dashes, exactly as World._build_scene builds them."""
    t, cfg = world.track, world.config
    dash = cfg.centerline_dash
    s = np.arange(0.0, t.length - dash, dash)
    xs, ys, _ = t.pose_at(s)
    pts = np.stack([xs, ys], axis=1)
    half = cfg.centerline_width / 2
    tangent = np.diff(pts, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-12
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    quads = []
    for i in range(0, len(pts) - 1, 2):
        a, b, nrm = pts[i], pts[i + 1], normal[i] * half
        quads.append(np.stack([a + nrm, a - nrm, b - nrm, b + nrm]))
    return quads


def _fill_exact(img: NDArray[np.uint8], pts: NDArray[np.float64], value: int) -> None:
    """Set the pixels whose centres (integer coordinates) lie in a convex polygon.

    Exact, unlike cv2's polygon fill (which rounds span ends outwards); used where
    the result is cached, since it is slower.
    """
    h, w = img.shape[:2]
    a, b = pts, np.roll(pts, -1, axis=0)
    lo, hi = np.minimum(a[:, 1], b[:, 1]), np.maximum(a[:, 1], b[:, 1])
    r0, r1 = max(0, math.ceil(lo.min())), min(h - 1, math.floor(hi.max()))
    if r1 < r0:
        return
    dy = b[:, 1] - a[:, 1]
    ok = dy != 0  # horizontal edges add nothing: their ends lie on the neighbouring edges
    a, b, lo, hi, dy = a[ok], b[ok], lo[ok], hi[ok], dy[ok]
    rows = np.arange(r0, r1 + 1, dtype=np.float64)
    x = a[:, :1] + (rows[None] - a[:, 1:2]) / dy[:, None] * (b[:, :1] - a[:, :1])
    on = (rows[None] >= lo[:, None]) & (rows[None] <= hi[:, None])
    left = np.ceil(np.where(on, x, np.inf).min(axis=0) - 1e-9)
    right = np.floor(np.where(on, x, -np.inf).max(axis=0) + 1e-9)
    c0, c1 = max(0, int(left.min())), min(w - 1, int(right.max()))
    if c1 < c0:
        return
    cols = np.arange(c0, c1 + 1, dtype=np.float64)
    mask = (cols[None] >= left[:, None]) & (cols[None] <= right[:, None])
    img[r0 : r1 + 1, c0 : c1 + 1][mask] = value


def _coverage(polys: list[NDArray[np.float64]], origin: NDArray, shape: tuple[int, int]) -> NDArray:
    """Area coverage (0..255) of a union of convex polygons on the texel grid."""
    ss = _SUPERSAMPLE
    h, w = shape
    out = np.zeros((h, w), dtype=np.uint8)
    rows_per_tile = 256
    scale = ss / _TEXEL
    pix = [((p - origin) * scale - 0.5) for p in polys]  # sub-texel centres at integers
    lo_y = np.array([p[:, 1].min() for p in pix]) if pix else np.zeros(0)
    hi_y = np.array([p[:, 1].max() for p in pix]) if pix else np.zeros(0)
    for r0 in range(0, h, rows_per_tile):
        r1 = min(h, r0 + rows_per_tile)
        fine = np.zeros(((r1 - r0) * ss, w * ss), dtype=np.uint8)
        y0, y1 = r0 * ss, r1 * ss
        for k in np.nonzero((hi_y >= y0 - 1) & (lo_y <= y1 + 1))[0]:
            _fill_exact(fine, pix[k] - np.array([0.0, y0]), 255)
        out[r0:r1] = cv2.resize(fine, (w, r1 - r0), interpolation=cv2.INTER_AREA)
    return out


def _coarse_grid(
    shape: tuple[int, int], origin: NDArray, border: NDArray[np.uint8], centre: NDArray[np.uint8]
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Coarse grids: which paint (centre line or border) is nearest, and the mesh shading."""
    factor = round(_SHADE_TEXEL / _TEXEL)
    h, w = (shape[0] + factor - 1) // factor, (shape[1] + factor - 1) // factor
    xs = origin[0] + (np.arange(w) + 0.5) * _SHADE_TEXEL
    ys = origin[1] + (np.arange(h) + 0.5) * _SHADE_TEXEL
    gx, gy = np.meshgrid(xs, ys)

    def dist_to(mask: NDArray[np.uint8]) -> NDArray[np.float32]:
        padded = np.zeros((h * factor, w * factor), dtype=np.uint8)
        padded[: mask.shape[0], : mask.shape[1]] = mask
        small = cv2.resize(padded, (w, h), interpolation=cv2.INTER_AREA)
        return cv2.distanceTransform((small < 8).astype(np.uint8), cv2.DIST_L2, 5)

    return dist_to(centre) < dist_to(border), _mesh_intensity(gx, gy)


_TEXTURE_CACHE: OrderedDict[str, _Textures] = OrderedDict()
# Kept: the most recent tracks' textures while they fit the byte budget (an env
# racing a pool of tracks comes back to each; a rebuild costs ~1 s per million
# texels), and never fewer than the last few.
_TEXTURE_CACHE_MIN = 4
_TEXTURE_CACHE_BYTES = 1 << 30


def _texture_bytes(tex: _Textures) -> int:
    arrays = [tex.road_cov, tex.border, tex.centerline, tex.paint_is_centre, tex.coarse_intensity]
    for mt in tex.modes.values():
        arrays += [mt.lower, mt.upper]
    return sum(a.nbytes for a in {id(a): a for a in arrays}.values())


def _scene_key(world: World) -> str:
    t, cfg = world.track, world.config
    h = hashlib.sha1()
    for arr in (t.center, t.inner, t.outer, *world.ground_extent):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    h.update(repr((cfg.border_width, cfg.centerline_width, cfg.centerline_dash)).encode())
    return h.hexdigest()


def scene_textures(world: World) -> _Textures:
    """The flat-layer rasters of a world's track (cached: worlds on one track share them)."""
    key = _scene_key(world)
    cached = _TEXTURE_CACHE.get(key)
    if cached is not None:
        _TEXTURE_CACHE.move_to_end(key)
        return cached
    t = world.track
    lo, hi = world.ground_extent
    origin = np.asarray(lo, dtype=np.float64)
    shape = (math.ceil((hi[1] - lo[1]) / _TEXEL), math.ceil((hi[0] - lo[0]) / _TEXEL))
    if shape[0] * shape[1] > MAX_TEXELS:
        # Building costs ~1 s per million texels: refuse rather than sit for minutes.
        side = math.sqrt(MAX_TEXELS) * _TEXEL
        raise RacingError(
            f"track {t.name!r} is too large for the camera: its ground is "
            f"{hi[0] - lo[0]:.0f} x {hi[1] - lo[1]:.0f} m, the camera's {_TEXEL * 100:g} cm "
            f"textures cover at most about {side:.0f} x {side:.0f} m; use observation 'state'"
        )
    road_cov = _coverage(_strip_triangles(t.inner, t.outer), origin, shape)
    bw = world.config.border_width / 2
    border = _coverage(_band_quads(t.inner, bw) + _band_quads(t.outer, bw), origin, shape)
    centre = _coverage(_dash_quads(world), origin, shape)
    is_centre, inten = _coarse_grid(shape, origin, border, centre)
    tex = _Textures(
        (float(origin[0]), float(origin[1])), road_cov, border, centre, is_centre, inten
    )
    _TEXTURE_CACHE[key] = tex
    while len(_TEXTURE_CACHE) > _TEXTURE_CACHE_MIN and (
        sum(_texture_bytes(t) for t in _TEXTURE_CACHE.values()) > _TEXTURE_CACHE_BYTES
    ):
        _TEXTURE_CACHE.popitem(last=False)
    return tex


# ---------------------------------------------------------------------- output modes
Mode = str  # "gray", "rgb" or "label"

# Label-mode codes of the flat layers. Road < ground < sky so that the far-plane cap
# (distant road shows the ground slab) and the horizon compose with max(), like the
# grayscale values do; thresholds half-way between codes undo bilinear blending.
_L_ROAD, _L_GROUND, _L_SKY = 20, 100, 255
_L_BORDER, _L_CENTRE = 64, 192


@dataclass(frozen=True)
class _ModeTextures:
    """Per output mode: two textures, one warp each.

    ``lower`` is sampled at the border height: channels (layer colour, border
    coverage, paint colour, unused) for gray/label, (R, G, B, border coverage)
    for rgb. ``upper`` is sampled at the centre-line height: the centre-line
    coverage (gray/label) or (paint R, G, B, centre-line coverage) (rgb). The
    layer colour is what z=0 shows (road or ground); parallax between z=0 and
    the border height moves the road/ground edge by under a third of a pixel,
    and that edge lies under the border band wherever it is nearer than a metre.
    """

    lower: NDArray[np.uint8]
    upper: NDArray[np.uint8]
    sky: tuple[int, ...]
    ground: tuple[int, ...]


def _upsample(coarse: NDArray, shape: tuple[int, int]) -> NDArray:
    factor = round(_SHADE_TEXEL / _TEXEL)
    big = np.repeat(np.repeat(coarse, factor, axis=0), factor, axis=1)
    return big[: shape[0], : shape[1]]


def _mode_textures(tex: _Textures, mode: Mode) -> _ModeTextures:
    shape = tex.border.shape
    cov = tex.road_cov.astype(np.float64) / 255.0
    is_centre = _upsample(tex.paint_is_centre, shape)
    if mode == "label":
        layer = np.round(_L_GROUND + (_L_ROAD - _L_GROUND) * cov).astype(np.uint8)
        paint = np.where(is_centre, _L_CENTRE, _L_BORDER).astype(np.uint8)
        lower = np.stack([layer, tex.border, paint, np.zeros_like(layer)], axis=-1)
        return _ModeTextures(lower, tex.centerline, (_L_SKY,), (_L_GROUND,))
    ground_rgb = shade_rgb(GROUND_RGBA, face_intensity(np.array([0.0, 0.0, 1.0])))
    inten = _upsample(tex.coarse_intensity, shape)
    road_rgb = shade_rgb(ROAD_RGBA, inten).astype(np.float64)
    layer_rgb = np.round(cov[..., None] * road_rgb + (1 - cov[..., None]) * ground_rgb)
    layer_rgb_u8: NDArray[np.uint8] = layer_rgb.astype(np.uint8)
    paint_rgb = np.where(
        is_centre[..., None], shade_rgb(CENTERLINE_RGBA, inten), shade_rgb(BORDER_RGBA, inten)
    ).astype(np.uint8)
    if mode == "rgb":
        lower = np.concatenate([layer_rgb_u8, tex.border[..., None]], axis=-1)
        upper = np.concatenate([paint_rgb, tex.centerline[..., None]], axis=-1)
        return _ModeTextures(
            np.ascontiguousarray(lower),
            np.ascontiguousarray(upper),
            (SKY_VALUE,) * 3,
            tuple(int(v) for v in ground_rgb),
        )
    layer = _gray(layer_rgb_u8)
    lower = np.stack([layer, tex.border, _gray(paint_rgb), np.zeros_like(layer)], axis=-1)
    return _ModeTextures(
        np.ascontiguousarray(lower),
        tex.centerline,
        (SKY_VALUE,),
        (int(_gray(ground_rgb[None])[0]),),
    )


# ---------------------------------------------------------------------- the camera
#: Box rows of ``FastCamera._objects`` (x, y, z, yaw, half extents) and their colours.
_BoxRows = tuple[list[tuple[float, ...]], list[tuple[int, int, int]]]


@dataclass(frozen=True)
class _LensGeometry:
    """Per-pixel rays of one lens, fixed in the car frame (x forward, y left, z up)."""

    offset: tuple[float, float]  # lens position relative to the car centre, metres
    height: float
    rays: NDArray[np.float64]  # (3, 3): car-frame ray = rays @ (col, row, 1); view depth 1
    basis: NDArray[np.float64]  # (3, 3) rows: right, up, forward (car frame)
    basis_rows: list[list[float]]  # the same, as plain floats (used per frame)


class FastCamera:
    """On-car camera by homography lookups and ray-cast boxes; same API as BulletCamera.

    ``render(world, car_index)`` returns uint8 (H, W, C) exactly like
    :class:`racing.sensing.bullet_camera.BulletCamera` (grayscale or RGB, mono or stereo, any
    size); :meth:`render_labels` returns the class id per pixel (``CLASS_*``)
    of each lens, for agreement checks. The scene's textures are built once per
    track (about 0.3 s) and shared.
    """

    def __init__(self, config: CameraConfig, world: World) -> None:
        self.config = config
        self._world_id = id(world)
        self._textures = scene_textures(world)
        self._mode_cache: dict[str, _ModeTextures] = {}
        # body id -> half extents and TinyRenderer's unshaded colour
        self._body_cache: dict[int, tuple[float, float, float, tuple[int, int, int]]] = {}
        # (world, its boxes_moved, rows): the box poses last read from PyBullet.
        self._boxes_read: tuple[World | None, int, _BoxRows] = (None, -1, ([], []))
        self._gray_cache: dict[tuple[int, int, int], int] = {}
        self._lenses = self._lens_geometry()
        tan_v = float(np.float32(math.tan(config.fov_v / 2.0)))
        self._tan = (tan_v * config.width / config.height, tan_v)
        self._setup_masks()
        # The picture mode's textures (about 0.3 s per track, shared) are built here,
        # with the env, rather than inside its first step.
        self._mode("gray" if config.grayscale else "rgb")

    # ------------------------------------------------------------------ geometry
    def _lens_geometry(self) -> list[_LensGeometry]:
        cfg = self.config
        pitch = math.radians(cfg.pitch_deg)
        forward = np.array([math.cos(pitch), 0.0, math.sin(pitch)])
        right = np.array([0.0, -1.0, 0.0])
        up = np.cross(right, forward)
        # PyBullet builds the projection in float32 from the vertical FOV and the aspect.
        tan_v = float(np.float32(math.tan(cfg.fov_v / 2.0)))
        tan_h = tan_v * cfg.width / cfg.height
        # Column i samples ndc_x = 2 i / W - 1; row r samples ndc_y = 1 - 2 (r + 1) / H.
        a_x = 2.0 * tan_h / cfg.width
        a_y = -2.0 * tan_v / cfg.height
        b_x, b_y = -tan_h, tan_v - 2.0 * tan_v / cfg.height
        cam = np.array([[a_x, 0.0, b_x], [0.0, a_y, b_y], [0.0, 0.0, 1.0]])
        rays = np.stack([right, up, forward], axis=1) @ cam
        basis = np.stack([right, up, forward])
        offsets = [(cfg.mount_forward, 0.0)]
        if cfg.stereo:
            half = cfg.stereo_baseline / 2
            offsets = [(cfg.mount_forward, half), (cfg.mount_forward, -half)]
        return [_LensGeometry(o, cfg.mount_height, rays, basis, basis.tolist()) for o in offsets]

    def _setup_masks(self) -> None:
        cfg = self.config
        lens = self._lenses[0]
        cols, rows = np.meshgrid(np.arange(cfg.width), np.arange(cfg.height))
        pix = np.stack([cols, rows, np.ones_like(cols)], axis=-1).astype(np.float64)
        ray_z = pix @ lens.rays[2]
        hits = ray_z < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            depth0 = np.where(hits, (ROAD_Z - lens.height) / ray_z, np.inf)
            depth_paint = np.where(hits, (BORDER_Z - lens.height) / ray_z, np.inf)
        self._row0 = int(np.argmax(hits.any(axis=1))) if hits.any() else cfg.height
        r0 = self._row0
        self._roi_size = (cfg.width, cfg.height - r0)
        # Rays that miss the ground show sky. The ground slab always crosses the near
        # plane, so TinyRenderer clips it and never far-tests it: beyond the far plane
        # the road is gone but the ground remains.
        # Grazing rays meet the plane beyond any ground (and would overflow the warp's
        # fixed-point coordinates): sky.
        lo, hi = self._textures_extent()
        reach = math.hypot(hi[0] - lo[0], hi[1] - lo[1]) + 1.0
        self._sky = ((~hits) | (depth0 > reach))[r0:]
        self._beyond_far = (hits & (depth0 > cfg.far))[r0:]
        self._paint_valid = np.where(
            hits & (depth_paint >= cfg.near) & (depth_paint <= cfg.far), 255, 0
        ).astype(np.uint8)[r0:]
        self._caps: dict[str, NDArray[np.uint8]] = {}
        self._paint_mask = np.zeros((cfg.height, cfg.width), dtype=np.uint8)
        self._zbuf = np.empty((cfg.height, cfg.width), dtype=np.float64)
        # Pixel (i, r) samples the camera ray (a_x i + b_x, a_y r + b_y, 1) (see _lens_geometry).
        tan_h, tan_v = self._tan
        self._pixel_ray = np.array(
            (
                2.0 * tan_h / cfg.width,
                -tan_h,
                -2.0 * tan_v / cfg.height,
                tan_v - 2.0 * tan_v / cfg.height,
            )
        )
        self._clip = np.array((cfg.near, cfg.far, tan_h, tan_v))
        # Output pixel (col, row - row0, 1) -> rays, for the homographies.
        shift = np.array([[1.0, 0, 0], [0, 1.0, r0], [0, 0, 1.0]])
        self._rays_roi_lists = [(lens.rays @ shift).tolist() for lens in self._lenses]
        ox, oy = self._textures.origin
        self._tex_offset = (ox / _TEXEL + 0.5, oy / _TEXEL + 0.5)

    def _textures_extent(self) -> tuple[tuple[float, float], tuple[float, float]]:
        tex = self._textures
        h, w = tex.border.shape
        ox, oy = tex.origin
        return (ox, oy), (ox + w * _TEXEL, oy + h * _TEXEL)

    def _cap(self, mode: Mode, mt: _ModeTextures) -> NDArray[np.uint8]:
        """Image max-composed onto the layer colour (gray/label): sky and far ground."""
        cap = self._caps.get(mode)
        if cap is None:
            cap = np.zeros(self._sky.shape, dtype=np.uint8)
            cap[self._beyond_far] = mt.ground[0]
            cap[self._sky] = mt.sky[0]
            self._caps[mode] = cap
        return cap

    def _mode(self, mode: Mode) -> _ModeTextures:
        mt = self._mode_cache.get(mode)
        if mt is None:
            mt = self._textures.modes.get(mode)
            if mt is None:
                mt = _mode_textures(self._textures, mode)
                self._textures.modes[mode] = mt
            self._mode_cache[mode] = mt
        return mt

    def _homography(
        self, lens_index: int, eye_x: float, eye_y: float, yaw: float, z: float
    ) -> NDArray[np.float64]:
        """Output pixel (col, row - row0) -> texel coordinates on the plane at height z.

        A pixel's ray meets the plane at eye + t * ray with t = (z - h) / ray_z; in
        homogeneous coordinates that is (eye * ray_z + (z - h) * ray, ray_z), linear
        in the pixel, so the map is a 3x3 matrix (plain floats: it is rebuilt per frame).
        """
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._rays_roi_lists[lens_index]
        c, s = math.cos(yaw), math.sin(yaw)
        k = (z - self._lenses[lens_index].height) / _TEXEL
        ox, oy = self._tex_offset
        ax, ay = eye_x / _TEXEL - ox, eye_y / _TEXEL - oy
        kc, ks = k * c, k * s
        return np.array(
            [
                [
                    ax * r20 + kc * r00 - ks * r10,
                    ax * r21 + kc * r01 - ks * r11,
                    ax * r22 + kc * r02 - ks * r12,
                ],
                [
                    ay * r20 + ks * r00 + kc * r10,
                    ay * r21 + ks * r01 + kc * r11,
                    ay * r22 + ks * r02 + kc * r12,
                ],
                [r20, r21, r22],
            ]
        )

    def _warp_plane(
        self,
        texture: NDArray[np.uint8],
        lens_index: int,
        eye_x: float,
        eye_y: float,
        yaw: float,
        z: float,
        border: tuple[float, ...],
    ) -> NDArray[np.uint8]:
        """The texture of the plane at height z as the lens sees it, over the ROI rows.

        One bilinear ``warpPerspective`` through :meth:`_homography`; pixels whose ray
        leaves the texture read ``border``.
        """
        return cv2.warpPerspective(
            texture,
            self._homography(lens_index, eye_x, eye_y, yaw, z),
            self._roi_size,
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=border,
        )

    def _eye(self, lens: _LensGeometry, x: float, y: float, yaw: float) -> tuple[float, float]:
        c, s = math.cos(yaw), math.sin(yaw)
        return x + c * lens.offset[0] - s * lens.offset[1], y + s * lens.offset[
            0
        ] + c * lens.offset[1]

    # ------------------------------------------------------------------ rendering
    def render(self, world: World, car_index: int) -> NDArray[np.uint8]:
        """The car's camera image, uint8 (H, W, C), as BulletCamera renders it."""
        cfg = self.config
        mode = "gray" if cfg.grayscale else "rgb"
        objects = self._objects(world)
        frames = [
            self._render_lens(world, car_index, k, mode, objects) for k in range(len(self._lenses))
        ]
        if mode == "gray":
            return frames[0][:, :, None] if len(frames) == 1 else np.stack(frames, axis=2)
        return frames[0] if len(frames) == 1 else np.concatenate(frames, axis=2)

    def render_labels(self, world: World, car_index: int) -> list[NDArray[np.uint8]]:
        """Class id (CLASS_*) of every pixel, one (H, W) array per lens."""
        objects = self._objects(world)
        return [
            self._render_lens(world, car_index, k, "label", objects)
            for k in range(len(self._lenses))
        ]

    def _render_lens(
        self,
        world: World,
        car_index: int,
        lens_index: int,
        mode: Mode,
        objects: tuple[NDArray[np.float64], NDArray[np.int64]],
    ) -> NDArray[np.uint8]:
        cfg = self.config
        if id(world) != self._world_id:  # rendering another world: its track and bodies
            self._world_id = id(world)
            self._textures = scene_textures(world)
            self._mode_cache.clear()
            self._body_cache.clear()
            self._tex_offset = (
                self._textures.origin[0] / _TEXEL + 0.5,
                self._textures.origin[1] / _TEXEL + 0.5,
            )
        mt = self._mode(mode)
        st = world.car_state(car_index)
        lens = self._lenses[lens_index]
        ex, ey = self._eye(lens, st.x, st.y, st.yaw)
        rgb = mode == "rgb"
        img = np.empty((cfg.height, cfg.width, 3) if rgb else (cfg.height, cfg.width), np.uint8)
        r0 = self._row0
        img[:r0] = mt.sky if rgb else mt.sky[0]
        if r0 < cfg.height:
            low_border = (*mt.sky, 0) if rgb else (mt.sky[0], 0, mt.sky[0], 0)
            low = self._warp_plane(mt.lower, lens_index, ex, ey, st.yaw, BORDER_Z, low_border)
            up = self._warp_plane(mt.upper, lens_index, ex, ey, st.yaw, CENTERLINE_Z, (0, 0, 0, 0))
            if rgb:
                layer = cv2.cvtColor(low, cv2.COLOR_RGBA2RGB)
                border_cov = cv2.extractChannel(low, 3)
                paint = cv2.cvtColor(up, cv2.COLOR_RGBA2RGB)
                centre_cov = cv2.extractChannel(up, 3)
                layer[self._beyond_far & np.any(layer != mt.sky, axis=-1)] = mt.ground
                layer[self._sky] = mt.sky
            elif mode == "gray":
                compose_gray(
                    low, up, self._cap(mode, mt), self._paint_valid, img, self._paint_mask, r0
                )
            else:
                layer, border_cov, paint = (cv2.extractChannel(low, k) for k in range(3))
                centre_cov = up
                cv2.max(layer, self._cap(mode, mt), dst=layer)
            if mode != "gray":
                self._flat_paint(layer, border_cov, paint, centre_cov, img, mode)
        else:
            self._paint_mask[:] = 0
            if mode == "label":
                img[:] = CLASS_SKY
        if mode == "label":
            img[:r0] = CLASS_SKY
        boxes, colours = objects
        if len(boxes):
            c, s = math.cos(st.yaw), math.sin(st.yaw)
            (l00, l01, l02), (l10, l11, l12), (l20, l21, l22) = lens.basis_rows
            view = np.array(  # world -> camera (right, up, depth) rows
                (
                    (l00 * c - l01 * s, l00 * s + l01 * c, l02),
                    (l10 * c - l11 * s, l10 * s + l11 * c, l12),
                    (l20 * c - l21 * s, l20 * s + l21 * c, l22),
                )
            )
            draw_boxes(
                img.reshape(cfg.height, cfg.width, -1),
                self._zbuf,
                self._paint_mask,
                boxes,
                colours,
                view,
                np.array((ex, ey, lens.height)),
                self._pixel_ray,
                self._clip,
                _LIGHT_ARRAY,
                _SHADING,
                _PAINT_TOP,
                _MODE_CODES[mode],
                CLASS_OBJECT,
            )
        return img

    def _flat_paint(
        self,
        layer: NDArray[np.uint8],
        border_cov: NDArray[np.uint8],
        paint: NDArray[np.uint8],
        centre_cov: NDArray[np.uint8],
        img: NDArray[np.uint8],
        mode: Mode,
    ) -> None:
        """RGB and label frames: paint where a line's coverage exceeds one half."""
        r0 = self._row0
        cv2.threshold(border_cov, 127, 255, cv2.THRESH_BINARY, dst=border_cov)
        cv2.threshold(centre_cov, 127, 255, cv2.THRESH_BINARY, dst=centre_cov)
        cv2.max(border_cov, centre_cov, dst=border_cov)
        cv2.bitwise_and(border_cov, self._paint_valid, dst=border_cov)
        self._paint_mask[r0:] = border_cov
        if mode == "label":
            img[r0:] = _layer_classes(layer, paint, border_cov)
        else:
            cv2.copyTo(paint, border_cov, layer)
            img[r0:] = layer

    # ------------------------------------------------------------------ objects
    def _objects(self, world: World) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """(x, y, z, yaw, half x, half y, half z) of every box and car, and their
        unshaded colours.

        Cars come from the world's car states (kept flat on the road, centre at half
        their height), boxes from PyBullet.
        """
        seen, moved, rows = self._boxes_read
        if seen is not world or moved != world.boxes_moved:  # boxes are static
            rows = self._read_boxes(world)
            self._boxes_read = (world, world.boxes_moved, rows)
        box_rows, box_colours = rows
        out = list(box_rows)
        colours = list(box_colours)
        for k, body in enumerate(world.car_ids):
            info = self._body_info(world, body)
            colours.append(info[3])
            st = world.car_state(k)
            out.append((st.x, st.y, info[2], st.yaw, info[0], info[1], info[2]))
        return (
            np.array(out, dtype=np.float64).reshape(-1, 7),
            np.array(colours, dtype=np.int64).reshape(-1, 3),
        )

    def _body_info(
        self, world: World, body: int
    ) -> tuple[float, float, float, tuple[int, int, int]]:
        """A body's half extents and base colour, read from PyBullet once and cached."""
        info = self._body_cache.get(body)
        if info is None:
            shape = world.client.getVisualShapeData(body)[0]
            ext = shape[3]
            info = (ext[0] / 2, ext[1] / 2, ext[2] / 2, _base_rgb(tuple(shape[7])))
            self._body_cache[body] = info
        return info

    def _read_boxes(self, world: World) -> _BoxRows:
        """The boxes' rows of :meth:`_objects` and their colours, read from PyBullet."""
        client = world.client
        out: list[tuple[float, ...]] = []
        colours = []
        for body in world.box_ids:
            info = self._body_info(world, body)
            colours.append(info[3])
            pos, orn = client.getBasePositionAndOrientation(body)
            qx, qy, qz, qw = orn
            # Boxes stand upright: only the yaw matters.
            yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            out.append((pos[0], pos[1], pos[2], yaw, info[0], info[1], info[2]))
        return out, colours


def _layer_classes(
    layer: NDArray[np.uint8], paint: NDArray[np.uint8], paint_mask: NDArray[np.uint8]
) -> NDArray[np.uint8]:
    """Label-mode codes of the flat layers -> CLASS_* ids."""
    out = np.where(
        layer < (_L_ROAD + _L_GROUND) // 2,
        CLASS_ROAD,
        np.where(layer < (_L_GROUND + _L_SKY) // 2, CLASS_GROUND, CLASS_SKY),
    ).astype(np.uint8)
    paint_cls = np.where(paint >= (_L_BORDER + _L_CENTRE) // 2, CLASS_CENTERLINE, CLASS_BORDER)
    return np.where(paint_mask > 0, paint_cls, out).astype(np.uint8)
