"""Where Mitsuba's sampling integrator puts a pass's samples on the film, so the local renderer can use the same.

``mi.render(scene, seed=s, spp=N)`` in a JIT variant (LLVM, CUDA) renders one
wavefront of W·H·N samples: sample ``i`` belongs to pixel ``i // N`` (row-major,
top row first), and its film position is the pixel's corner plus the first
``next_2d()`` of the scene's ``independent`` sampler, seeded with
``sampler.seed(s + base, W·H·N)`` (``base``: the sampler's own ``seed``
parameter). That sampler gives lane ``i`` the PCG32 generator seeded with
``sample_tea_32(s + base, i)`` (Mitsuba 3.9, ``src/samplers/independent.cpp``;
measured equal here, ``tests/mitsuba/test_samples.py``), so the position of any
sample follows from its index alone: :func:`pass_positions` computes it for
any subset of the samples, inside the kernel that uses it, without storing
the wavefront's positions.

A scalar variant renders image blocks whose sampler streams interleave with
the paths' own dimensions: its positions cannot be reproduced, and the local
renderer keeps its own stratified samples there (docs/design.md §2).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

__all__ = ["PassSamples", "pass_positions", "sampler_seed"]

#: Seeds are 32-bit in Mitsuba's samplers.
_SEED_MASK = (1 << 32) - 1


def sampler_seed(render_seed: int, base_seed: int) -> int:
    """The seed Mitsuba's ``independent`` sampler is given: the render's seed plus the sampler's own (mod 2³²)."""
    return (int(render_seed) + int(base_seed)) & _SEED_MASK


@dataclass(frozen=True)
class PassSamples:
    """The samples of one reference pass, or a contiguous share of each pixel's samples of it.

    Attributes
    ----------
    seed : int
        The seed Mitsuba's sampler is given (:func:`sampler_seed`).
    spp : int
        Samples per pixel of the pass (its wavefront is W·H·spp).
    first, count : int
        This share: samples ``first … first + count − 1`` of every pixel
        (default the whole pass).
    """

    seed: int
    spp: int
    first: int = 0
    count: int = 0

    def __post_init__(self) -> None:
        if self.count == 0:
            object.__setattr__(self, "count", self.spp - self.first)
        if not (0 <= self.first and self.count >= 1 and self.first + self.count <= self.spp):
            raise ValueError(f"samples {self.first}..{self.first + self.count - 1} are not in a pass of "
                             f"{self.spp} samples per pixel")

    def split(self, most: int) -> list[PassSamples]:
        """This pass in shares of at most ``most`` samples per pixel (to bound the memory of a frame)."""
        return [PassSamples(self.seed, self.spp, s, min(most, self.spp - s)) for s in range(0, self.spp, most)]


def pass_positions(mi: ModuleType, width: int, height: int, samples: PassSamples, index: Any) -> tuple[Any, Any]:
    """Normalised film positions (x, y) ∈ [0, 1]² of samples, exactly as Mitsuba's JIT render places them.

    Parameters
    ----------
    mi : module
        ``mitsuba`` with a JIT variant set.
    width, height : int
        The film's size.
    samples : PassSamples
        Which pass (and which share of each pixel's samples).
    index : mitsuba.UInt32
        Sample numbers within the share: ``pixel · count + j`` for the j-th
        sample of the share in a pixel.

    Returns
    -------
    (mitsuba.Float, mitsuba.Float)
        The positions, in Mitsuba's float32 arithmetic: (column + u)·(1/W) and
        (row + v)·(1/H), (u, v) the lane's first two PCG32 draws.
    """
    import drjit as dr

    count = samples.count
    pixel = index // count
    # the seed and the share's first sample as opaque values: every pass runs the kernels of the first
    first = dr.opaque(mi.UInt32, samples.first)
    lane = pixel * samples.spp + (index - pixel * count) + first  # the sample's lane in the wavefront
    v0, v1 = mi.sample_tea_32(dr.opaque(mi.UInt32, samples.seed), lane)
    rng = mi.PCG32()
    rng.seed(mi.UInt64(v0), mi.UInt64(v1))
    u = rng.next_float32()
    v = rng.next_float32()
    row = pixel // width
    col = pixel - row * width
    x = (mi.Float(col) + u) * float(np.float32(1.0 / width))
    y = (mi.Float(row) + v) * float(np.float32(1.0 / height))
    return x, y
