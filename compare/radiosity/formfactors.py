"""Form factors with visibility: cosine-weighted rays from every element through Mitsuba's BVH, stored sparsely.

Method
------
The form factor F_ij from element i to element j (the fraction of the light
leaving a Lambertian element i that reaches j unoccluded) is the probability
that a ray leaving i, from a point uniform on i in a cosine-distributed
direction, first hits j (Nusselt's analogue)::

    F_ij = (1/A_i) ∫_{A_i} ∫_Ω [ray (x, ω) first hits j] · cos θ / π dω dx.

Each element casts N rays (``rays``): N strata of a cosine-weighted
hemisphere (jittered k × k grid, Malley's method), each paired with one of N
strata of the element's area (the pairing k → k·g mod N, g coprime to N near
0.618·N, so that neighbouring directions start from distant points), and
F̂_ij = (hits on j)/N. Rays that escape give the element's sky fraction, rays
that reach the back of a one-sided patch (or of an emitter) are absorbed
there.

Buried area. Where objects touch or intersect (a box standing on the floor,
sunk into it), part of a patch lies inside a solid: a closed one-sided mesh,
whose inside no light reaches and no camera sees. A ray whose first hit is the
inside of such a solid (the absorbing back of a closed mesh: from outside one
always meets its front first) starts from buried area; it is not counted, and
the element's *exposed fraction* φ_i is the share of its rays that are. The
element then stands for its exposed part only: F̂_ij, the sky and back
fractions are over the counted rays, and its area is φ_i·A_i everywhere the
area enters (reciprocity, the solve, the energy balance, the display's
vertex weights). A constant patch that straddled a box's outline would
otherwise hold the mean of lit floor and dark buried floor, and send a part of
its light into the box: light lost along every contact, first order in the
patch size. Every ray is a real ray against the scene's own triangles: visibility
is exact, there is no hemicube aliasing, and the error is Monte Carlo error
that can be stated: F̂_ij is a mean of N indicators, with variance at most
F_ij(1 − F_ij)/N (stratification only lowers it). The cost is N rays per
element, so the matrix has at most N entries per row: O(E·N) memory and time,
not the O(E²) of a full matrix.

Reciprocity and closure
-----------------------
The estimates satisfy A_i F_ij = A_j F_ji only in expectation. The solver
needs it exactly (progressive refinement shoots with the shooter's form
factors, Gauss–Seidel gathers with the receiver's; energy is conserved only
with both the same), so the exchange areas are symmetrised, Ĝ = (A F̂ +
(A F̂)ᵀ)/2 (the mean of the two independent estimates of each exchange), and
scaled symmetrically, G = D Ĝ D with D diagonal, so that each row sum equals
the element's ray-estimated hit fraction A_i·(1 − ŝ_i − b̂_i) (symmetric
Sinkhorn–Knopp scaling; Larsen & Howell 1986 and Lawson 1995 smooth Monte Carlo
exchange factors the same way). Then F = A⁻¹G is exactly reciprocal, and
Σ_j F_ij + s_i + b_i = 1 for every element: closed where the rays say so.
Where the exchange graph is bipartite (two facing planes and nothing else) the
row sums cannot all be met; the scaling then stops where it no longer
changes, and what is left of each row is given to its sky and back fractions,
so that closure and energy balance still hold exactly (:attr:`FormFactors.closure_residual`
says by how much the rows had to deviate from the rays' estimate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .device import NO_FACE, DeviceScene, element_lanes, rng

__all__ = ["FormFactors", "RayCounts", "pairing", "reciprocal", "trace_form_factors"]

#: Most rays of one kernel launch (elements are traced in chunks of at most this many rays).
CHUNK_RAYS = 1 << 23
#: Streams of the per-lane random generators.
STREAM_FORM_FACTORS = 1
#: Stream of each element's random shift of the stratum pairing.
STREAM_PAIRING = 4
#: What a ray reached besides an element, as offsets from the element count E in a ray's target.
SKY, BACK, BURIED = 0, 1, 2


def pairing(n: int) -> int:
    """The multiplier g of the stratum pairing k → k·g mod n: coprime to n, nearest 0.618·n (module notes)."""
    g = max(1, round(0.6180339887 * n))
    for step in range(n):
        for c in (g - step, g + step):
            if 1 <= c < n and math.gcd(c, n) == 1:
                return c
    return 1


@dataclass(frozen=True, eq=False)
class RayCounts:
    """What the form-factor rays of every element hit, before reciprocity.

    Attributes
    ----------
    rays : int
        N, per element.
    hits : scipy.sparse.csr_array, (E, E) float64
        F̂_ij = (rays of i that first hit element j) / (counted rays of i).
    sky, back : ndarray, (E,)
        Fractions of each element's counted rays that escape, or hit an absorbing side.
    exposed : ndarray, (E,)
        φ_i: the fraction of each element's rays that are counted (that do not
        start inside a solid; module notes).
    emitted : ndarray, (E, 3)
        The rays' share of the first shot of the emitters over the exposed
        part: Σ w_B·π·L_e / (counted rays) over the rays that hit an
        emitter's front (w_B the rays' weight in the multiple-importance
        combination with the emitter samples of :mod:`~compare.radiosity.firstshot`) [W/m²].
    """

    rays: int
    hits: sp.csr_array
    sky: np.ndarray
    back: np.ndarray
    exposed: np.ndarray
    emitted: np.ndarray


@dataclass(frozen=True, eq=False)
class FormFactors:
    """Reciprocal, closed form factors of the elements (module notes).

    Attributes
    ----------
    matrix : scipy.sparse.csr_array, (E, E) float64
        F_ij, with A_i F_ij = A_j F_ji exactly (to float64 rounding).
    sky, back : ndarray, (E,)
        Escaping and absorbed fractions: Σ_j F_ij + sky_i + back_i = 1.
    raw : RayCounts
        The rays' estimates.
    scaling_iterations : int
        Iterations of the symmetric scaling.
    closure_residual : float
        Largest |Σ_j F_ij − Σ_j F̂_ij| over the rows: by how much a row of the
        reciprocal matrix differs from its rays' hit fraction (0 where the
        scaling met every row).
    """

    matrix: sp.csr_array
    sky: np.ndarray
    back: np.ndarray
    raw: RayCounts
    scaling_iterations: int
    closure_residual: float


def trace_form_factors(device: DeviceScene, *, rays: int, light_samples: int, seed: int) -> RayCounts:
    """Cast ``rays`` cosine-weighted rays from every element (module notes) and count what they hit.

    ``light_samples`` is the number of emitter samples per element of the first
    shot, for the rays' weights in the multiple-importance combination.
    """
    e_count = device.element_count
    per_chunk = max(1, CHUNK_RAYS // rays)
    rows, cols, counts = [], [], []
    sky, back, buried = np.zeros(e_count), np.zeros(e_count), np.zeros(e_count)
    emitted = np.zeros((e_count, 3))
    for e0 in range(0, e_count, per_chunk):
        e1 = min(e_count, e0 + per_chunk)
        target, em = _trace_chunk(device, e0, e1, rays, light_samples, seed)
        r, c, k = _count(target.reshape(e1 - e0, rays), e_count)
        special = c >= e_count
        for out, code in ((sky, SKY), (back, BACK), (buried, BURIED)):
            sel = c == e_count + code
            np.add.at(out, r[sel] + e0, k[sel])
        rows.append(r[~special] + e0)
        cols.append(c[~special])
        counts.append(k[~special])
        if em is not None:
            emitted[e0:e1] = em
    counted = rays - buried
    per_ray = 1.0 / np.where(counted > 0, counted, 1.0)
    row = np.concatenate(rows)
    hits = sp.csr_array((np.concatenate(counts) * per_ray[row], (row, np.concatenate(cols))),
                        shape=(e_count, e_count))
    hits.sum_duplicates()
    return RayCounts(rays=rays, hits=hits, sky=sky * per_ray, back=back * per_ray, exposed=counted / rays,
                     emitted=emitted * (rays * per_ray)[:, None])


def _trace_chunk(device: DeviceScene, e0: int, e1: int, rays: int, light_samples: int,
                 seed: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The target of every ray of elements e0..e1 − 1 (an element, or E + SKY, BACK, BURIED), and their emission.

    The emission is the mean over all N rays (the caller rescales it to the counted ones).
    """
    mi, dr = device.mi, device.dr
    e_count = device.element_count
    m = math.isqrt(rays)
    g = pairing(rays)
    e, k, gen, patch, n, n_face = element_lanes(device, e0, e1, rays, seed, STREAM_FORM_FACTORS)
    # the area stratum paired with direction stratum k, shifted at random per element: over the shifts every
    # (area, direction) pair of strata is equally likely, so the estimate is unbiased (a fixed pairing is not)
    shift = rng(mi, seed, STREAM_PAIRING, e).next_uint32() % rays
    kp = (k * g + shift) % rays
    up = mi.Point2f((mi.Float(kp % m) + gen.next_float32()) / m, (mi.Float(kp // m) + gen.next_float32()) / m)
    ud = mi.Point2f((mi.Float(k % m) + gen.next_float32()) / m, (mi.Float(k // m) + gen.next_float32()) / m)
    p = device.point_in(device.corners, patch, mi.warp.square_to_uniform_triangle(up))
    local = mi.warp.square_to_cosine_hemisphere(ud)
    d = mi.Frame3f(n).to_world(local)
    o = device.offset(p, n_face, d)
    pi = device.intersect(device.segment(o, d, dr.inf))
    valid = pi.is_valid()
    face = dr.select(valid, pi.prim_index, 0)
    n_hit = dr.gather(mi.Vector3f, device.face_normal, face, valid)
    front = dr.dot(d, n_hit) < 0
    patch_hit, _ = device.locate(face, pi.prim_uv, valid)
    element = device.element(patch_hit, front, valid)
    # an absorbing back of a closed mesh is the inside of a solid: the ray started in buried area
    inside = dr.gather(mi.Bool, device.face_closed, face, valid)
    absorbed = dr.select(inside, e_count + BURIED, e_count + BACK)
    target = dr.select(valid, dr.select(element == NO_FACE, absorbed, element), e_count + SKY)
    em = None
    if device.emitters:
        emitter = dr.gather(mi.UInt32, device.face_emitter, face, valid)
        lit = valid & front & (emitter != NO_FACE)
        cos_e = -dr.dot(d, n_hit)
        p_light = device.emitter_pdf_solid_angle(emitter, dr.square(pi.t), cos_e, lit)
        p_ray = local.z / dr.pi  # cosine-weighted
        w = rays * p_ray / (rays * p_ray + light_samples * p_light)
        radiance = dr.gather(mi.Color3f, device.emitter_radiance, emitter, lit)
        contribution = dr.select(lit, radiance * (w * dr.pi), 0.0)
        em_sum = dr.block_sum(contribution, rays)
        dr.eval(target, em_sum)
        em = np.asarray(em_sum.numpy(), dtype=np.float64).T / rays  # Dr.Jit gives a colour array as (3, N)
    else:
        dr.eval(target)
    return np.asarray(target.numpy()), em


def _count(target: np.ndarray, e_count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, column, count) of every distinct target of each row of ``target`` (E_c, N)."""
    s = np.sort(target, axis=1).astype(np.int64)
    n_rows, n = s.shape
    flat = s.reshape(-1)
    start = np.ones(flat.shape[0], dtype=bool)
    start[1:] = flat[1:] != flat[:-1]
    start[::n] = True  # every row starts a run
    first = np.flatnonzero(start)
    count = np.diff(np.append(first, flat.shape[0]))
    return first // n, flat[first], count.astype(np.float64)


def reciprocal(raw: RayCounts, area: np.ndarray, *, tol: float = 1e-12, max_iterations: int = 1000) -> FormFactors:
    """Reciprocal and closed form factors from the rays' estimates (module notes).

    ``area`` is each element's whole area; reciprocity holds for the exposed
    areas φ_i·A_i: φ_i A_i F_ij = φ_j A_j F_ji.
    """
    area = np.asarray(area, dtype=np.float64) * raw.exposed  # the exposed part of each element
    g = sp.csr_array(raw.hits.multiply(area[:, None]))
    g_sym = sp.csr_array((g + g.T) * 0.5)
    g_sym.sum_duplicates()
    target = area * np.asarray(raw.hits.sum(axis=1)).reshape(-1)
    d = np.where(target > 0, 1.0, 0.0)
    scale = float(area.max()) if area.size else 1.0
    previous = None
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007  (the count is reported)
        rows = d * (g_sym @ d)
        ok = rows > 0
        d = np.where(ok, d * np.sqrt(np.where(ok, target, 0.0) / np.where(ok, rows, 1.0)), 0.0)
        met = np.abs(rows - target).max(initial=0.0) <= tol * scale
        still = previous is not None and np.abs(rows - previous).max(initial=0.0) <= tol * scale
        if met or still:
            break
        previous = rows
    coo = g_sym.tocoo()
    safe = np.where(area > 0, area, 1.0)
    data = coo.data * d[coo.row] * d[coo.col] / safe[coo.row]
    keep = data > 0
    matrix = sp.csr_array((data[keep], (coo.row[keep], coo.col[keep])), shape=g_sym.shape)
    matrix.sum_duplicates()
    row_sum = np.asarray(matrix.sum(axis=1)).reshape(-1)
    hit_fraction = target / safe
    lost = np.where(raw.exposed > 0, 1.0 - row_sum, 0.0)  # a buried element sends nothing anywhere
    raw_lost = raw.sky + raw.back
    share = np.where(raw_lost > 0, raw.sky / np.where(raw_lost > 0, raw_lost, 1.0), 1.0)
    return FormFactors(matrix=matrix, sky=lost * share, back=lost * (1.0 - share), raw=raw,
                       scaling_iterations=it, closure_residual=float(np.abs(row_sum - hit_fraction).max(initial=0.0)))
