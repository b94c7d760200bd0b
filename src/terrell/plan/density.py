"""The source resolution a relativistic view needs, per direction of the panorama (capture planning).

The aberration map is conformal, and its local scale is the Doppler factor: light seen along d′ with
D = λ_observed/λ_rest = γ(1 − **β**·d′) comes from a patch of the panorama that the view magnifies D
times in every direction, since dΩ′/dΩ = D² (docs/design.md §3). An output pixel that spans 1/ρ′
radians (ρ′ its pixels per radian there) therefore spans 1/(Dρ′) radians of the panorama, and a
source that is to give every output pixel a texel of its own needs, along the object-frame direction
d that d′ sees,

    ρ(d) = D(d′) · ρ′(d′)        pixels per radian of the panorama,

with ρ′ the *finer* of the output projection's two local pixel densities where its pixels are not
square on the sphere (docs/design.md §10):

* perspective (f_x, f_y): the larger singular value of the pixel → ray Jacobian's inverse; for square
  pixels f/cos²θ at the angle θ from the axis (radial; across it f/cos θ);
* fisheye, equidistant r = fα: across the radius fα/sin α (along it f); equisolid r = 2f sin(α/2):
  across f/cos(α/2) (along it f cos(α/2));
* equirect W × H: max(W/2π, H/π), its density along the meridians and on the equator. Towards its
  poles an equirect's rows hold ever more pixels per radian of longitude (W/(2π cos φ)), the format's
  own redundancy rather than detail anyone sees, and a source equirect is counted the same way
  (:func:`equirect_density`), so that a W × H render of a W × H panorama at rest needs exactly 1×.

The functions here evaluate ρ per object-frame direction (for a map of the sphere) and per output
pixel (for the view's maximum and the share of its pixels a source falls short on). Motion is carried
as a :class:`~terrell.physics.boost.Velocity` and the aberration in its split form (docs/design.md §3,
as in :mod:`terrell.physics.kernels`), so a plan is exact at any rapidity.

References
----------
- D. Weiskopf, U. Kobras, H. Ruder, "An image-based approach to special relativistic rendering",
  IEEE Visualization 2000 (capture as future work).
- docs/design.md §2 (pixel mappings), §3 (aberration, D, dΩ′/dΩ = D²), §10 (this plan).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.options import FisheyeModel, Projection
from terrell.physics.boost import Velocity
from terrell.projections.camera import Intrinsics, camera_intrinsics, orientation_matrix
from terrell.projections.equirect import direction_to_equirect, equirect_to_direction

__all__ = [
    "DEFAULT_MAP_HEIGHT",
    "DEFAULT_SAMPLES",
    "Plan",
    "SourceResolutionWarning",
    "ViewGeometry",
    "dense_directions",
    "equirect_density",
    "output_density",
    "pixel_rays",
    "plan_views",
    "required_along",
    "required_density",
    "sample_view",
    "sphere_map",
    "view_geometry",
    "view_points",
]

#: Output pixel centres sampled along a view's longer side (every pixel of a smaller view). The
#: required density is smooth over the image, so a 256-sample grid finds its maximum to well under
#: 1 % (tests/plan check it against every pixel).
DEFAULT_SAMPLES = 256
#: Rows of the sphere map (equirect, twice as many columns): 0.5° cells.
DEFAULT_MAP_HEIGHT = 360
#: Most map cells evaluated at once (bounds the temporary arrays to a few tens of MiB).
_MAP_CHUNK = 1 << 18


class SourceResolutionWarning(UserWarning):
    """A source panorama too coarse for a view (``terrell render`` and ``terrell movie`` warn with it;
    ``python -W ignore::terrell.plan.SourceResolutionWarning`` silences it)."""


@dataclass(frozen=True, eq=False)
class ViewGeometry:
    """One view as the plan needs it: the motion, the camera's orientation, projection and pixels.

    Attributes
    ----------
    motion : Velocity
        The observer's velocity in the object frame (direction and rapidity, exact at any speed).
    rotation : ndarray, shape (3, 3)
        Camera-to-world rotation (:func:`terrell.projections.camera.orientation_matrix`).
    projection, fisheye_model : str
        The output projection and the fisheye's lens model.
    size : (width, height)
        Output size in pixels.
    intrinsics : (f_x, f_y, p_x, p_y)
        Focal lengths and principal point in pixels (:func:`~terrell.projections.camera.camera_intrinsics`;
        unused for equirect).
    """

    motion: Velocity
    rotation: NDArray[np.float64]
    projection: Projection
    fisheye_model: FisheyeModel
    size: tuple[int, int]
    intrinsics: Intrinsics

    def key(self) -> tuple:
        """What makes two views the same view (a film at constant speed repeats one)."""
        return (self.motion, self.rotation.tobytes(), self.projection, self.fisheye_model, self.size, self.intrinsics)


def view_geometry(
    motion: Velocity,
    look: tuple[float, float, float],
    *,
    projection: Projection = "perspective",
    size: tuple[int, int],
    fov: float = math.pi / 2,
    fisheye_model: FisheyeModel = "equidistant",
    frustum: tuple[float, float, float, float] | None = None,
) -> ViewGeometry:
    """A :class:`ViewGeometry` from the parameters of a render.

    Parameters
    ----------
    motion : Velocity
        The observer's velocity.
    look : (yaw, pitch, roll)
        Camera orientation, radians (docs/design.md §1).
    projection, fisheye_model : str
        As for :func:`terrell.render`.
    size : (width, height)
        Output size in pixels.
    fov : float
        Horizontal field of view, radians (not used for equirect or with a frustum).
    frustum : (left, right, up, down), optional
        An off-axis perspective frustum, radians.
    """
    width, height = (int(s) for s in size)
    intrinsics = camera_intrinsics(
        projection, width, height, fov if projection != "equirect" else 1.0, fisheye_model, frustum
    )
    return ViewGeometry(motion, orientation_matrix(*look), projection, fisheye_model, (width, height), intrinsics)


def equirect_density(width: int) -> float:
    """Pixels per radian of a ``width``-wide equirect panorama: W/2π along every meridian (and on the
    equator; more along the rows towards the poles, which this does not count)."""
    return float(width) / (2.0 * math.pi)


def pixel_rays(geometry: ViewGeometry, x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Camera-space unit rays of image points (x, y) of a view, and which points see anything.

    The maps of docs/design.md §2 in numpy (the renderer's are compiled:
    :func:`terrell.projections.camera.camera_rays`, which tests/plan compare them with).

    Parameters
    ----------
    geometry : ViewGeometry
    x, y : array_like
        Image points in pixels from the top-left corner (pixel centres at +½); they broadcast.

    Returns
    -------
    rays : ndarray, shape (..., 3)
    valid : ndarray of bool, shape (...)
    """
    x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    width, height = geometry.size
    if geometry.projection == "equirect":
        return equirect_to_direction(x, y, width, height), np.ones(x.shape, dtype=bool)
    focal_x, focal_y, centre_x, centre_y = geometry.intrinsics
    cx, cy = x - centre_x, centre_y - y
    if geometry.projection == "perspective":
        q = np.stack([cx, cy * (focal_x / focal_y), np.full(x.shape, focal_x)], axis=-1)
        return q / np.linalg.norm(q, axis=-1, keepdims=True), np.ones(x.shape, dtype=bool)
    r = np.hypot(cx, cy)
    if geometry.fisheye_model == "equidistant":
        alpha = r / focal_x
        valid = alpha <= math.pi
    else:
        s = r / (2.0 * focal_x)
        valid = s <= 1.0
        alpha = 2.0 * np.arcsin(np.minimum(s, 1.0))
        valid &= alpha <= math.pi
    scale = np.divide(np.sin(alpha), r, out=np.zeros_like(r), where=r > 0.0)
    rays = np.stack([cx * scale, cy * scale, np.cos(alpha)], axis=-1)
    return rays, valid


def view_points(
    geometry: ViewGeometry, rays: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Image points (x, y) of camera-space unit rays, and whether each falls inside the image.

    The inverse of :func:`pixel_rays`; "inside" is the image's rectangle [0, W] × [0, H] (and, for
    a perspective view, in front of the camera).
    """
    ray = np.asarray(rays, dtype=np.float64)
    width, height = geometry.size
    if geometry.projection == "equirect":
        x, y = direction_to_equirect(ray, width, height)
        return x, y, np.ones(x.shape, dtype=bool)
    focal_x, focal_y, centre_x, centre_y = geometry.intrinsics
    lx, ly, lz = ray[..., 0], ray[..., 1], ray[..., 2]
    if geometry.projection == "perspective":
        ahead = lz > 0.0
        safe = np.where(ahead, lz, 1.0)
        x, y = centre_x + focal_x * lx / safe, centre_y - focal_y * ly / safe
        inside = ahead
    else:
        rho = np.hypot(lx, ly)
        alpha = np.arctan2(rho, lz)
        r = focal_x * alpha if geometry.fisheye_model == "equidistant" else 2.0 * focal_x * np.sin(0.5 * alpha)
        scale = np.divide(r, rho, out=np.zeros_like(rho), where=rho > 0.0)
        x, y = centre_x + lx * scale, centre_y - ly * scale
        inside = np.ones(x.shape, dtype=bool)
    inside = inside & (x >= 0.0) & (x <= width) & (y >= 0.0) & (y <= height)
    return x, y, inside


def output_density(geometry: ViewGeometry, rays: ArrayLike) -> NDArray[np.float64]:
    """The output's pixels per radian along camera-space unit rays: the finer of its two local
    densities (module docstring; the perspective's in closed form from the pixel → ray Jacobian of
    docs/design.md §2).

    Returns
    -------
    ndarray, shape (...)
        ρ′ ≥ 0 in pixels per radian (inf where a perspective ray is not in front of the camera).
    """
    ray = np.asarray(rays, dtype=np.float64)
    lx, ly, lz = ray[..., 0], ray[..., 1], ray[..., 2]
    width, height = geometry.size
    if geometry.projection == "equirect":
        return np.full(lx.shape, max(width / (2.0 * math.pi), height / math.pi))
    focal_x, focal_y = geometry.intrinsics[:2]
    if geometry.projection == "perspective":
        return _perspective_density(lx, ly, lz, focal_x, focal_y)
    alpha = np.arctan2(np.hypot(lx, ly), lz)
    if geometry.fisheye_model == "equidistant":
        # Across the radius fα/sin α, along it f: the former is the finer (α/sin α ≥ 1).
        sinc = np.where(alpha > 0.0, np.sin(alpha) / np.where(alpha > 0.0, alpha, 1.0), 1.0)
        with np.errstate(divide="ignore"):
            return focal_x / sinc
    with np.errstate(divide="ignore"):
        return focal_x / np.cos(0.5 * alpha)


def required_density(geometry: ViewGeometry, directions: ArrayLike) -> NDArray[np.float64]:
    """Source pixels per radian a view needs along object-frame view directions: D·ρ′ (module
    docstring), 0 for directions the view does not see.

    Parameters
    ----------
    geometry : ViewGeometry
    directions : array_like, shape (..., 3)
        Unit view directions d in the object frame (directions on the panorama).

    Returns
    -------
    ndarray, shape (...)
        ρ(d) in pixels per radian of the panorama.
    """
    d = np.asarray(directions, dtype=np.float64)
    motion = geometry.motion
    n = np.array(motion.direction)
    # Object → observer frame: the boost with −β; D = 1/(γ(1 + β·d)) from the same q.
    observed, q = _boost(d, -n, motion)
    doppler = 1.0 / (motion.gamma * q)
    camera = observed @ geometry.rotation
    _, _, inside = view_points(geometry, camera)
    with np.errstate(invalid="ignore"):
        density = doppler * output_density(geometry, camera)
    return np.where(inside, density, 0.0)


def required_along(geometry: ViewGeometry, rays: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The required density along camera-space unit rays of a view (the observer's side of
    :func:`required_density`): D(d′)·ρ′ with d′ the rays turned into the world, D = γ(1 − **β**·d′).

    Returns
    -------
    density : ndarray, shape (...)
        ρ in pixels per radian of the panorama.
    directions : ndarray, shape (..., 3)
        The object-frame view directions the rays see.
    """
    ray = np.asarray(rays, dtype=np.float64)
    motion = geometry.motion
    directions, q = _boost(ray @ geometry.rotation.T, np.array(motion.direction), motion)
    return motion.gamma * q * output_density(geometry, ray), directions


def sample_view(
    geometry: ViewGeometry, samples: int = DEFAULT_SAMPLES
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The required density at a grid of a view's pixel centres, and the object-frame directions they see.

    The grid holds every pixel of a view whose sides are at most ``samples``, else ``samples`` centres
    along the longer side and as many in proportion along the other, evenly spaced from the first
    pixel's centre to the last's (so the corners are in it).

    Returns
    -------
    density : ndarray, shape (N,)
        ρ = D·ρ′ in pixels per radian of the panorama at each valid sample.
    directions : ndarray, shape (N, 3)
        The object-frame view directions the samples see.
    """
    width, height = geometry.size
    longer = max(width, height)
    count_x = width if longer <= samples else max(2, min(width, round(samples * width / longer)))
    count_y = height if longer <= samples else max(2, min(height, round(samples * height / longer)))
    x = np.linspace(0.5, width - 0.5, count_x) if count_x > 1 else np.array([0.5 * width])
    y = np.linspace(0.5, height - 0.5, count_y) if count_y > 1 else np.array([0.5 * height])
    rays, valid = pixel_rays(geometry, *np.meshgrid(x, y))
    return required_along(geometry, rays[valid])


@dataclass(frozen=True)
class Plan:
    """What a view, or every frame of a film, needs of its source (:func:`plan_views`).

    Attributes
    ----------
    required_density : float
        The most source pixels per radian any output pixel needs (the maximum over the sphere).
    worst_direction : (x, y, z)
        The object-frame direction where it is needed.
    worst_frame : int
        The view (frame) that needs it.
    frames : int
        Views planned.
    source_density : float or None
        The source's pixels per radian, if one was given.
    short_fraction, short_fraction_2x : float or None
        The share of output pixels (of all frames) where the source falls short of the requirement,
        and short by more than 2×.
    """

    required_density: float
    worst_direction: tuple[float, float, float]
    worst_frame: int
    frames: int
    source_density: float | None = None
    short_fraction: float | None = None
    short_fraction_2x: float | None = None

    @property
    def shortfall(self) -> float | None:
        """required/source at the worst direction (> 1: the source is too coarse there)."""
        return None if self.source_density is None else self.required_density / self.source_density

    @property
    def worst_yaw_pitch(self) -> tuple[float, float]:
        """The worst direction's yaw and pitch, radians (docs/design.md §1)."""
        x, y, z = self.worst_direction
        return math.atan2(x, z), math.asin(max(-1.0, min(1.0, y)))


def plan_views(
    geometries: Sequence[ViewGeometry], *, source_density: float | None = None, samples: int = DEFAULT_SAMPLES
) -> Plan:
    """The requirement of one view or of every frame of a film, and where a source falls short.

    Parameters
    ----------
    geometries : sequence of ViewGeometry
        The views (a film's frames, in order); repeated views are evaluated once.
    source_density : float, optional
        The source's pixels per radian (:func:`equirect_density`).
    samples : int
        Pixel centres along each view's longer side (:func:`sample_view`).
    """
    if not geometries:
        raise ValueError("plan_views needs at least one view")
    best, worst, frame = -1.0, (0.0, 0.0, 1.0), 0
    total = short = short_2x = 0
    cache: dict[tuple, tuple[float, tuple[float, float, float], int, int, int]] = {}
    for index, geometry in enumerate(geometries):
        key = geometry.key()
        if key not in cache:
            density, directions = sample_view(geometry, samples)
            peak, where = 0.0, (0.0, 0.0, 1.0)  # an empty view's
            if density.size:
                k = int(np.argmax(density))
                x, y, z = (float(c) for c in directions[k])
                peak, where = float(density[k]), (x, y, z)
            over = int(np.count_nonzero(density > source_density)) if source_density else 0
            over_2x = int(np.count_nonzero(density > 2.0 * source_density)) if source_density else 0
            cache[key] = (peak, where, int(density.size), over, over_2x)
        peak, where, count, over, over_2x = cache[key]
        if peak > best:
            best, worst, frame = peak, where, index
        total, short, short_2x = total + count, short + over, short_2x + over_2x
    fractions = (short / total, short_2x / total) if source_density and total else (None, None)
    return Plan(best, worst, frame, len(geometries), source_density, *fractions)


def sphere_map(geometries: Sequence[ViewGeometry], height: int = DEFAULT_MAP_HEIGHT) -> NDArray[np.float64]:
    """The required density over the whole sphere: an equirect map (``height`` × 2·``height``, the
    layout of docs/design.md §2) of ρ at each cell's centre, the maximum over the views; 0 where no
    view sees.

    Each cell is mapped into each view (object → observer frame → image), so the map has no holes
    however strongly a view magnifies or minifies the panorama.
    """
    height = int(height)
    if height < 1:
        raise ValueError(f"map height must be at least 1, got {height}")
    width = 2 * height
    v, u = np.mgrid[0:height, 0:width]
    directions = equirect_to_direction(u + 0.5, v + 0.5, width, height).reshape(-1, 3)
    result = np.zeros(directions.shape[0])
    seen: set[tuple] = set()
    for geometry in geometries:
        key = geometry.key()
        if key in seen:
            continue
        seen.add(key)
        for start in range(0, directions.shape[0], _MAP_CHUNK):
            part = slice(start, start + _MAP_CHUNK)
            np.maximum(result[part], required_density(geometry, directions[part]), out=result[part])
    return result.reshape(height, width)


def dense_directions(
    geometries: Sequence[ViewGeometry],
    threshold: float,
    *,
    density_map: NDArray[np.float64] | None = None,
    samples: int = DEFAULT_SAMPLES,
) -> NDArray[np.float64]:
    """Object-frame directions where some view needs more than ``threshold`` pixels per radian: the
    map's cells above it and the sampled pixels' directions above it (which find a region smaller
    than a map cell). Shape (N, 3)."""
    found = []
    if density_map is not None:
        height, width = density_map.shape
        v, u = np.nonzero(density_map > threshold)
        found.append(equirect_to_direction(u + 0.5, v + 0.5, width, height).reshape(-1, 3))
    seen: set[tuple] = set()
    for geometry in geometries:
        key = geometry.key()
        if key in seen:
            continue
        seen.add(key)
        density, directions = sample_view(geometry, samples)
        found.append(directions[density > threshold])
    return np.concatenate(found) if found else np.empty((0, 3))


# --- private helpers --------------------------------------------------------------------------------


def _boost(
    d: NDArray[np.float64], n: NDArray[np.float64], motion: Velocity
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The aberration of unit view directions d by the motion along unit n, and q = 1 − β n·d.

    With n the motion's direction this maps observer → object frame, with −n object → observer
    (docs/design.md §3); the numpy twin of :func:`terrell.physics.kernels.rest_direction_scalar`, in
    its split form: u = |d − n|²/2, q = (1 − β) + βu, d_∥ = ((1 − β) − u)/q, d_⊥/(γq). Nothing
    cancels at any rapidity.
    """
    beta, one_minus_beta, gamma = motion.speed, motion.one_minus_speed, motion.gamma
    u = 0.5 * np.sum((d - n) ** 2, axis=-1)
    q = one_minus_beta + beta * u
    along = (one_minus_beta - u) / q
    across = 1.0 / (gamma * q)
    c = (1.0 - u)[..., None]
    return (d - c * n) * across[..., None] + along[..., None] * n, q


def _perspective_density(lx, ly, lz, focal_x: float, focal_y: float) -> NDArray[np.float64]:
    """The finer pixel density of a pinhole along unit rays: 1/σ_min of J = ∂r/∂(x, y).

    With ∂r/∂x = (e_x − r r_x) l_z/f_x and ∂r/∂y = −(e_y − r r_y) l_z/f_y (docs/design.md §2, |q| = 1/l_z),
    JᵀJ = l_z² [[(1 − r_x²)/f_x², r_x r_y/(f_x f_y)], [r_x r_y/(f_x f_y), (1 − r_y²)/f_y²]], whose
    determinant is l_z⁶/(f_x f_y)². Its smallest eigenvalue is det/λ_max, so ρ′ = √(λ_max/det); for
    square pixels λ_max = l_z²/f² and ρ′ = f/l_z² = f/cos²θ.
    """
    ahead = lz > 0.0
    z = np.where(ahead, lz, 1.0)
    a = (1.0 - lx * lx) * z * z / (focal_x * focal_x)
    b = (1.0 - ly * ly) * z * z / (focal_y * focal_y)
    c = lx * ly * z * z / (focal_x * focal_y)
    largest = 0.5 * (a + b) + np.hypot(0.5 * (a - b), c)
    density = np.sqrt(largest) * (focal_x * focal_y) / z**3
    return np.where(ahead, density, np.inf)
