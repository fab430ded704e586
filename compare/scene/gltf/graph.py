"""A glTF scene's node hierarchy: which nodes it holds, and each node's world matrix.

A node's local matrix is its ``matrix`` (column-major) or T·R·S of its
``translation``, ``rotation`` (a unit quaternion x, y, z, w) and ``scale``; its
world matrix is its parent's times its own (glTF 2.0 §3.5). The hierarchy
must be a forest: a node that is its own ancestor (a cycle), or the child of
two parents, is an error at the ``children`` entry that makes it so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import SceneError
from .container import GltfFile
from .schema import pointer

__all__ = ["Placed", "local_matrix", "placed_nodes", "quaternion_matrix"]


@dataclass(frozen=True)
class Placed:
    """A node of the chosen scene and where it stands: ``world`` is world_from_node (4×4, float64)."""

    index: int
    world: np.ndarray
    name: str


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """The 3×3 rotation of a unit quaternion (x, y, z, w), normalised first."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def local_matrix(g: GltfFile, index: int) -> np.ndarray:
    """The node's parent_from_node matrix (module notes)."""
    node = g.doc["nodes"][index]
    ptr = pointer("nodes", index)
    if "matrix" in node:
        if any(k in node for k in ("translation", "rotation", "scale")):
            raise g.error(ptr + "/matrix", "a node has a matrix or translation/rotation/scale, not both")
        m = np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
        if not np.allclose(m[3], [0, 0, 0, 1], atol=0):
            raise g.error(ptr + "/matrix", f"the matrix's last row is {m[3].tolist()}, not [0, 0, 0, 1]: "
                                           "a node transform is affine")
        return m
    q = np.asarray(node.get("rotation", [0.0, 0.0, 0.0, 1.0]), dtype=np.float64)
    if not abs(np.linalg.norm(q) - 1.0) < 1e-3:
        raise g.error(ptr + "/rotation", f"rotation {q.tolist()} is not a unit quaternion (norm "
                                         f"{np.linalg.norm(q):.6g})")
    m = np.eye(4)
    m[:3, :3] = quaternion_matrix(q) * np.asarray(node.get("scale", [1.0, 1.0, 1.0]), dtype=np.float64)
    m[:3, 3] = node.get("translation", [0.0, 0.0, 0.0])
    return m


def _parents(g: GltfFile) -> dict[int, int]:
    """Each child node → its parent; an error for a node with two parents or a cycle."""
    nodes = g.doc.get("nodes", [])
    parent: dict[int, int] = {}
    for i, node in enumerate(nodes):
        for k, child in enumerate(node.get("children", [])):
            where = pointer("nodes", i, "children", k)
            if child == i:
                raise g.error(where, f"node {i} is its own child: the node graph has a cycle")
            if child in parent:
                raise g.error(where, f"node {child} is already a child of node {parent[child]}: "
                                     "a node has one parent (the node graph must be a forest)")
            parent[child] = i
    for i in range(len(nodes)):  # walk up from every node: a cycle never reaches a root
        seen, at = {i}, i
        while at in parent:
            at = parent[at]
            if at in seen:
                k = nodes[parent[i]]["children"].index(i) if i in parent else 0
                raise g.error(pointer("nodes", parent.get(i, i), "children", k),
                              f"node {i} is its own ancestor: the node graph has a cycle")
            seen.add(at)
    return parent


def placed_nodes(g: GltfFile, scene: int) -> list[Placed]:
    """Every node of scene ``scene``, depth first from its roots in order, with its world matrix."""
    parent = _parents(g)
    roots = g.doc["scenes"][scene].get("nodes", [])
    for k, r in enumerate(roots):
        if r in parent:
            raise SceneError.single(g.file, pointer("scenes", scene, "nodes", k),
                                    f"node {r} is a root of the scene and a child of node {parent[r]}")
    out: list[Placed] = []
    stack = [(r, np.eye(4)) for r in reversed(roots)]
    while stack:
        i, above = stack.pop()
        world = above @ local_matrix(g, i)
        name = g.doc["nodes"][i].get("name") or f"node{i}"
        out.append(Placed(i, world, name))
        stack.extend((c, world) for c in reversed(g.doc["nodes"][i].get("children", [])))
    return out
