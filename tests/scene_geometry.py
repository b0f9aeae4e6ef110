"""Independent geometry on a view's own meshes (coal, not mag's collision model), for the tests of `mag view`."""

from __future__ import annotations

import coal
import numpy as np
import trimesh


def bvh_of(mesh: trimesh.Trimesh) -> coal.BVHModelOBBRSS:
    """A coal BVH of a trimesh's triangles."""
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(mesh.faces), len(mesh.vertices))
    bvh.addVertices(np.asarray(mesh.vertices, dtype=float))
    bvh.addTriangles(np.asarray(mesh.faces, dtype=np.int32))
    bvh.endModel()
    return bvh


def gap_to_object(scene, parts: list[int], size, n: int) -> float:  # noqa: ANN001 - a mag GraspScene
    """[m] The least coal distance at the scene's instant ``n`` between its ``parts`` (their meshes as drawn) and the
    held box of edges ``size`` (the scene's last part, its pose as drawn)."""
    obj = coal.Transform3s(scene.poses[n, -1][:3, :3], scene.poses[n, -1][:3, 3])
    return min(coal.distance(bvh_of(scene.parts[g].mesh), coal.Transform3s(scene.poses[n, g][:3, :3],
                             scene.poses[n, g][:3, 3]), coal.Box(*size), obj, coal.DistanceRequest(),
                             coal.DistanceResult()) for g in parts)
