"""Triangles into Mitsuba: the one ``mi.Mesh`` upload that the reference and the local renderer share.

Both renderers hand Mitsuba the scene's own world-space tessellation (float64
here, float32 in Mitsuba): the reference one mesh per object
(:func:`compare.mitsuba.bridge.mesh_object`), the local renderer one mesh of
every object for its visibility (:mod:`compare.local.raycast`). Both go through
:func:`upload_mesh`, so both see the very same float32 triangles.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["upload_mesh"]


def upload_mesh(mi: ModuleType, name: str, positions: npt.ArrayLike, faces: npt.ArrayLike, *,
                normals: npt.ArrayLike | None = None, texcoords: npt.ArrayLike | None = None,
                props: Mapping[str, Any] | None = None) -> Any:
    """An ``mi.Mesh`` holding the given triangles (float32 and uint32, as Mitsuba stores them).

    Parameters
    ----------
    mi : module
        ``mitsuba`` with a variant set.
    name : str
        The mesh's name (its ``to_string``); in a loaded scene its id
        (``shape.id()``) is its key in the scene dict.
    positions : array_like, (V, 3)
        Vertex positions, world space (rounded to float32 here).
    faces : array_like, (F, 3)
        Vertex indices of each triangle.
    normals : array_like, (V, 3), optional
        Vertex normals; without them Mitsuba shades with the face normals.
    texcoords : array_like, (V, 2), optional
        Texture coordinates (glTF's convention: (0, 0) the image's top-left
        corner, as Mitsuba's ``bitmap`` and :mod:`compare.filtering` read
        them); Mitsuba interpolates them into ``si.uv``.
    props : mapping, optional
        Properties of the shape, e.g. ``{"bsdf": ..., "emitter": ...}``
        (loaded Mitsuba objects).

    Returns
    -------
    mitsuba.Mesh
    """
    positions = np.asarray(positions)
    faces = np.asarray(faces)
    p = mi.Properties()
    for k, v in (props or {}).items():
        p[k] = v
    mesh = mi.Mesh(name, positions.reshape(-1, 3).shape[0], faces.reshape(-1, 3).shape[0], props=p,
                   has_vertex_normals=normals is not None, has_vertex_texcoords=texcoords is not None)
    params = mi.traverse(mesh)

    def buffer(key: str, values: npt.ArrayLike, dtype: npt.DTypeLike) -> Any:
        # the buffer type differs between variants (a JIT array in LLVM/CUDA, a dynamic array in scalar)
        flat: np.ndarray = np.ascontiguousarray(np.asarray(values).reshape(-1), dtype=dtype)
        return type(params[key])(flat)

    params["vertex_positions"] = buffer("vertex_positions", positions, np.float32)
    params["faces"] = buffer("faces", faces, np.uint32)
    if normals is not None:
        params["vertex_normals"] = buffer("vertex_normals", np.asarray(normals), np.float32)
    if texcoords is not None:
        params["vertex_texcoords"] = buffer("vertex_texcoords", np.asarray(texcoords), np.float32)
    params.update()
    return mesh
