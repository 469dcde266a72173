"""Per-pixel kernels of the fast camera, compiled with Numba.

Two loops over pixels that would cost hundreds of Python operations per frame:

* :func:`draw_boxes` ray-casts the visible faces of upright boxes (obstacles and
  cars) into a camera image with a depth buffer. Each pixel's ray is the one
  TinyRenderer samples (column ``i`` at the screen point ``x = i``, rows
  likewise), a face covers the pixel when the ray meets the face's rectangle in
  front of the near plane, and the nearest face wins, as in TinyRenderer's
  z-buffer. The painted lines, a few millimetres above the road, hide a body's
  lowest strip: a hit below ``paint_top`` on a pixel that shows paint is left
  to the paint.
* :func:`compose_gray` merges the warped flat layers of a grayscale frame
  (road/ground, border coverage, paint colour, centre-line coverage).

Shading follows TinyRenderer (see :mod:`racing.sensing.fast_camera`); the grayscale
conversion is OpenCV's fixed-point ``RGB2GRAY`` (``(9798 R + 19235 G + 3735 B +
2^14) >> 15``, checked against ``cv2.cvtColor`` in the tests).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

MODE_GRAY, MODE_RGB, MODE_LABEL = 0, 1, 2
_GRAY_R, _GRAY_G, _GRAY_B, _GRAY_SHIFT = 9798, 19235, 3735, 15


@numba.njit(cache=True, nogil=True)
def gray_level(r: int, g: int, b: int) -> int:
    """OpenCV's RGB -> gray of one 8-bit colour."""
    return (_GRAY_R * r + _GRAY_G * g + _GRAY_B * b + (1 << (_GRAY_SHIFT - 1))) >> _GRAY_SHIFT


@numba.njit(cache=True, nogil=True)
def _shade(base: NDArray[np.int64], nx: float, ny: float, nz: float, light: NDArray[np.float64],
           coeffs: NDArray[np.float64], out: NDArray[np.int64]) -> None:  # fmt: skip
    """TinyRenderer's flat shading of an unshaded colour on a face with unit normal n."""
    n_dot_l = nx * light[0] + ny * light[1] + nz * light[2]
    reflect_z = 2.0 * n_dot_l * nz - light[2]
    specular = max(0.0, reflect_z) ** coeffs[3]
    inten = coeffs[0] + coeffs[1] * max(0.0, n_dot_l) + coeffs[2] * specular
    for k in range(3):
        out[k] = min(255, math.floor(base[k] * inten + 1e-9))


@numba.njit(cache=True, nogil=True)
def draw_boxes(
    img: NDArray[np.uint8],  # (H, W, C): C = 1 (gray, label) or 3 (rgb)
    zbuf: NDArray[np.float64],  # (H, W) scratch
    paint_mask: NDArray[np.uint8],  # (H, W): > 0 where the frame shows paint
    boxes: NDArray[np.float64],  # (N, 7): x, y, z (centre), yaw, half x, half y, half z
    base: NDArray[np.int64],  # (N, 3): unshaded colours
    view: NDArray[np.float64],  # (3, 3): world -> camera (right, up, depth) rows
    eye: NDArray[np.float64],  # (3,): lens position
    pixel_ray: NDArray[np.float64],  # (4,): ray (a_x i + b_x, a_y r + b_y, 1) of pixel (i, r)
    clip: NDArray[np.float64],  # (4,): near, far, tan_h, tan_v
    light: NDArray[np.float64],  # (3,): unit light direction
    coeffs: NDArray[np.float64],  # (4,): ambient, diffuse, specular, specular exponent
    paint_top: float,
    mode: int,
    label: int,
) -> None:
    """Draw the faces of the boxes that look at the eye, nearest first wins."""
    height, width = zbuf.shape
    zbuf[:] = np.inf
    near, far, tan_h, tan_v = clip[0], clip[1], clip[2], clip[3]
    ax, bx, ay, by = pixel_ray[0], pixel_ray[1], pixel_ray[2], pixel_ray[3]
    norm_h, norm_v = math.hypot(1.0, tan_h), math.hypot(1.0, tan_v)
    rgb = np.empty(3, dtype=np.int64)
    colour = np.empty(3, dtype=np.int64)
    centre = np.empty(3)
    axes = np.empty((3, 3))  # the face's normal and its two in-plane axes (world)
    cam = np.empty((3, 3))
    halves = np.empty(2)
    corner_c = np.empty(4)
    corner_r = np.empty(4)
    corner_z = np.empty(4)
    for n in range(boxes.shape[0]):
        px, py, pz, oyaw, hx, hy, hz = boxes[n]
        dx, dy, dz = px - eye[0], py - eye[1], pz - eye[2]
        xr = view[0, 0] * dx + view[0, 1] * dy + view[0, 2] * dz
        yu = view[1, 0] * dx + view[1, 1] * dy + view[1, 2] * dz
        d = view[2, 0] * dx + view[2, 1] * dy + view[2, 2] * dz
        rad = math.sqrt(hx * hx + hy * hy + hz * hz)
        # Bounding sphere against the near and far planes and the four sides.
        if d + rad < near or d - rad > far:
            continue
        if (xr - d * tan_h) / norm_h > rad or (-xr - d * tan_h) / norm_h > rad:
            continue
        if (yu - d * tan_v) / norm_v > rad or (-yu - d * tan_v) / norm_v > rad:
            continue
        co, so = math.cos(oyaw), math.sin(oyaw)
        # The eye in the box's frame decides which faces look at it.
        lx = co * (eye[0] - px) + so * (eye[1] - py)
        ly = -so * (eye[0] - px) + co * (eye[1] - py)
        lz = eye[2] - pz
        for face in range(5):
            if face == 0:
                if lx <= hx:
                    continue
                normal_half = hx
                axes[0, 0], axes[0, 1], axes[0, 2] = co, so, 0.0
                axes[1, 0], axes[1, 1], axes[1, 2] = -so, co, 0.0
                halves[0], halves[1] = hy, hz
            elif face == 1:
                if lx >= -hx:
                    continue
                normal_half = hx
                axes[0, 0], axes[0, 1], axes[0, 2] = -co, -so, 0.0
                axes[1, 0], axes[1, 1], axes[1, 2] = -so, co, 0.0
                halves[0], halves[1] = hy, hz
            elif face == 2:
                if ly <= hy:
                    continue
                normal_half = hy
                axes[0, 0], axes[0, 1], axes[0, 2] = -so, co, 0.0
                axes[1, 0], axes[1, 1], axes[1, 2] = co, so, 0.0
                halves[0], halves[1] = hx, hz
            elif face == 3:
                if ly >= -hy:
                    continue
                normal_half = hy
                axes[0, 0], axes[0, 1], axes[0, 2] = so, -co, 0.0
                axes[1, 0], axes[1, 1], axes[1, 2] = co, so, 0.0
                halves[0], halves[1] = hx, hz
            else:
                if lz <= hz:
                    continue
                normal_half = hz
                axes[0, 0], axes[0, 1], axes[0, 2] = 0.0, 0.0, 1.0
                axes[1, 0], axes[1, 1], axes[1, 2] = co, so, 0.0
                halves[0], halves[1] = hx, hy
            # Second in-plane axis: vertical for side faces, across for the top.
            if face < 4:
                axes[2, 0], axes[2, 1], axes[2, 2] = 0.0, 0.0, 1.0
            else:
                axes[2, 0], axes[2, 1], axes[2, 2] = -so, co, 0.0
            # Face centre relative to the eye, then everything in camera coordinates.
            centre[0] = dx + normal_half * axes[0, 0]
            centre[1] = dy + normal_half * axes[0, 1]
            centre[2] = dz + normal_half * axes[0, 2]
            for k in range(3):
                for m in range(3):
                    cam[k, m] = (
                        view[m, 0] * axes[k, 0] + view[m, 1] * axes[k, 1] + view[m, 2] * axes[k, 2]
                    )
            cx = view[0, 0] * centre[0] + view[0, 1] * centre[1] + view[0, 2] * centre[2]
            cy = view[1, 0] * centre[0] + view[1, 1] * centre[1] + view[1, 2] * centre[2]
            cz = view[2, 0] * centre[0] + view[2, 1] * centre[1] + view[2, 2] * centre[2]
            hu, hv = halves[0], halves[1]
            # Screen bounds from the corners; a face crossing the near plane spans the frame.
            crosses = False
            for q in range(4):
                su = hu if q == 0 or q == 3 else -hu
                sv = hv if q < 2 else -hv
                qx = cx + su * cam[1, 0] + sv * cam[2, 0]
                qy = cy + su * cam[1, 1] + sv * cam[2, 1]
                qz = cz + su * cam[1, 2] + sv * cam[2, 2]
                corner_z[q] = qz
                if qz < near:
                    crosses = True
                    continue
                corner_c[q] = (qx / (qz * tan_h) + 1.0) * width / 2
                corner_r[q] = (1.0 - qy / (qz * tan_v)) * height / 2 - 1.0
            if corner_z.max() < near:
                continue  # wholly nearer than the near plane
            if crosses:
                c0, c1, r0, r1 = 0, width - 1, 0, height - 1
            else:
                c0 = max(0, math.floor(corner_c.min()))
                c1 = min(width - 1, math.ceil(corner_c.max()))
                r0 = max(0, math.floor(corner_r.min()))
                r1 = min(height - 1, math.ceil(corner_r.max()))
                if c1 < c0 or r1 < r0:
                    continue
            nx_w, ny_w, nz_w = axes[0, 0], axes[0, 1], axes[0, 2]
            if mode == MODE_LABEL:
                colour[0] = label
            else:
                _shade(base[n], nx_w, ny_w, nz_w, light, coeffs, rgb)
                if mode == MODE_GRAY:
                    colour[0] = gray_level(rgb[0], rgb[1], rgb[2])
                else:
                    colour[0], colour[1], colour[2] = rgb[0], rgb[1], rgb[2]
            nxc, nyc, nzc = cam[0, 0], cam[0, 1], cam[0, 2]
            plane = nxc * cx + nyc * cy + nzc * cz  # < 0: the face looks at the eye
            for r in range(r0, r1 + 1):
                ry = ay * r + by
                for i in range(c0, c1 + 1):
                    rx = ax * i + bx
                    denom = nxc * rx + nyc * ry + nzc
                    if denom >= 0.0:
                        continue
                    t = plane / denom  # view depth of the hit
                    if t < near or (t > far and not crosses) or t >= zbuf[r, i]:
                        continue
                    qx, qy, qz = t * rx - cx, t * ry - cy, t - cz
                    if abs(qx * cam[1, 0] + qy * cam[1, 1] + qz * cam[1, 2]) > hu:
                        continue
                    if abs(qx * cam[2, 0] + qy * cam[2, 1] + qz * cam[2, 2]) > hv:
                        continue
                    if paint_mask[r, i]:
                        z_hit = eye[2] + view[0, 2] * t * rx + view[1, 2] * t * ry + view[2, 2] * t
                        if z_hit < paint_top:
                            continue
                    zbuf[r, i] = t
                    for k in range(img.shape[2]):
                        img[r, i, k] = colour[k]


@numba.njit(cache=True, nogil=True)
def compose_gray(
    low: NDArray[np.uint8],  # (h, w, 4): layer, border coverage, paint colour, unused
    centre_cov: NDArray[np.uint8],  # (h, w)
    cap: NDArray[np.uint8],  # (h, w): max-composed onto the layer (sky, far ground)
    paint_valid: NDArray[np.uint8],  # (h, w): paint lies between the near and far planes
    img: NDArray[np.uint8],  # (H, W): rows row0.. are written
    paint_mask: NDArray[np.uint8],  # (H, W): rows row0.. are written (255 = paint)
    row0: int,
) -> None:
    """A grayscale frame's flat layers: paint where a line's coverage exceeds one half."""
    h, w = centre_cov.shape
    for r in range(h):
        for c in range(w):
            on = (low[r, c, 1] > 127 or centre_cov[r, c] > 127) and paint_valid[r, c] > 0
            if on:
                paint_mask[row0 + r, c] = 255
                img[row0 + r, c] = low[r, c, 2]
            else:
                paint_mask[row0 + r, c] = 0
                img[row0 + r, c] = max(low[r, c, 0], cap[r, c])
