"""Closed-form ray casts against a world's obstacles, compiled with numba.

The simulated lidar casts 360 rays per step. In numpy that is some 40 array operations on
360 elements, each paying numpy's per-call overhead, and the scan cost more than the
physics of a step. These kernels run the same arithmetic beam by beam, in the same order
and without fast-math, so they give the numpy formulas' results bit for bit (tested
against them).

Obstacles are vertical prisms standing on the floor, packed as float64 rows:

- cylinders ``(n, 4)``: centre x, centre y, radius, height;
- boxes ``(m, 7)``: centre x, centre y, half size x, half size y, cos(yaw), sin(yaw), height.

A ray starts at (ox, oy) with the unit floor-plane direction (dx, dy) and counts from
``t_min``: it meets an obstacle where it enters it at t >= t_min, or at t_min itself when its
start lies inside. Obstacles no taller than ``height`` (the scan plane) are not seen; pass
``-inf`` to see all of them.

Compiled functions are cached on disk next to this file (numba's ``cache=True``), so only
the first process after an install or an edit compiles them (about a second).
"""
import math

import numba
import numpy as np

__all__ = ['first_hits', 'lidar_ranges']

# numpy's error model: x / 0.0 gives +-inf or NaN as in numpy, not ZeroDivisionError.
_JIT = {'nopython': True, 'cache': True, 'error_model': 'numpy', 'nogil': True}


@numba.jit(**_JIT)
def _min(a: float, b: float) -> float:
    """``np.minimum`` of two floats: NaN if either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a < b else b


@numba.jit(**_JIT)
def _max(a: float, b: float) -> float:
    """``np.maximum`` of two floats: NaN if either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a > b else b


@numba.jit(**_JIT)
def _ray_hit(ox: float, oy: float, dx: float, dy: float, t_min: float, height: float,
             cylinders: np.ndarray, boxes: np.ndarray) -> float:
    """Distance along one ray to the first obstacle it meets, inf if none."""
    best = math.inf
    for k in range(cylinders.shape[0]):
        if cylinders[k, 3] <= height:
            continue
        fx = cylinders[k, 0] - ox
        fy = cylinders[k, 1] - oy
        r = cylinders[k, 2]
        b = fx * dx + fy * dy
        disc = b * b - (fx * fx + fy * fy - r * r)
        if disc >= 0.0:
            root = math.sqrt(disc)
            t = _max(b - root, t_min)
            if b + root >= t_min and t < best:
                best = t
    for k in range(boxes.shape[0]):
        if boxes[k, 6] <= height:
            continue
        hx, hy, bc, bs = boxes[k, 2], boxes[k, 3], boxes[k, 4], boxes[k, 5]
        rx = ox - boxes[k, 0]
        ry = oy - boxes[k, 1]
        lx = rx * bc + ry * bs
        ly = -rx * bs + ry * bc
        ldx = dx * bc + dy * bs
        ldy = -dx * bs + dy * bc
        t1x = (-hx - lx) / ldx
        t2x = (hx - lx) / ldx
        t1y = (-hy - ly) / ldy
        t2y = (hy - ly) / ldy
        t_near = _max(_min(t1x, t2x), _min(t1y, t2y))
        t_far = _min(_max(t1x, t2x), _max(t1y, t2y))
        # A NaN bound (a ray along a side) fails these comparisons, as in numpy.
        if t_near <= t_far:
            t = _max(t_near, t_min)
            if t_far >= t_min and t < best:
                best = t
    return best


@numba.jit(**_JIT)
def first_hits(origin: np.ndarray, dx: np.ndarray, dy: np.ndarray, t_min: np.ndarray,
               height: float, cylinders: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(N, B) distance along ray (n, b) from ``origin[n]`` (N, 2) to its first obstacle.

    ``dx``, ``dy``, ``t_min``: (N, B) float64 (see the module docstring).
    """
    n, m = dx.shape
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            out[i, j] = _ray_hit(origin[i, 0], origin[i, 1], dx[i, j], dy[i, j],
                                 t_min[i, j], height, cylinders, boxes)
    return out


@numba.jit(**_JIT)
def lidar_ranges(sensor: np.ndarray, dirs: np.ndarray, range_min: float, range_max: float,
                 noise: np.ndarray, cylinders: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(B,) lidar ranges from ``sensor`` (x, y, z) along the unit 3D beams ``dirs`` (B, 3).

    Each beam is cast from range_min to range_max against the obstacles (those taller than
    the sensor) and, where the beams dip enough to meet it within twice range_max, the floor
    z = 0. Distances are along the beam. A hit reads its distance plus ``noise`` (B,) clipped
    to [range_min, range_max] (an empty ``noise``: exact); a beam that hits nothing reads inf.
    """
    beams = dirs.shape[0]
    sz = sensor[2]
    lowest = -math.inf
    for i in range(beams):
        lowest = _max(lowest, -dirs[i, 2])
    check_floor = lowest * 2.0 * range_max >= sz
    noisy = noise.shape[0] > 0
    out = np.empty(beams)
    for i in range(beams):
        # The beam's floor-plane part, and distance on the floor to distance along the beam.
        flat = math.hypot(dirs[i, 0], dirs[i, 1])
        t = _ray_hit(sensor[0], sensor[1], dirs[i, 0] / flat, dirs[i, 1] / flat,
                     range_min * flat, sz, cylinders, boxes) / flat
        if check_floor:
            down = -dirs[i, 2]
            floor = sz / down if down > 0 else math.inf
            if floor >= range_min:
                t = _min(t, floor)
        if t <= range_max:
            if noisy:
                t = _min(_max(t + noise[i], range_min), range_max)
            out[i] = t
        else:
            out[i] = math.inf
    return out
