"""Independent geometry (coal and Pinocchio on the URDFs and a view's own meshes, not mag's collision model)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import trimesh

from mag.inputs.robot_library import example_robot_data_root, resolve_named_robot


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


def placed_urdf_geometry(robot: str, q: dict[str, float] | None = None
                         ) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryData]:
    """A named robot's whole URDF model (every joint, fingers too), its collision geometry and that geometry placed
    at the neutral configuration with the joints of ``q`` (name -> value [rad or m]) set."""
    urdf, _ = resolve_named_robot(robot)
    full = pin.buildModelFromUrdf(str(urdf))
    share = str(example_robot_data_root().parents[1])
    geom = pin.buildGeomFromUrdf(full, str(urdf), pin.COLLISION, package_dirs=[share])
    config = pin.neutral(full)
    for name, value in (q or {}).items():
        config[full.idx_qs[full.getJointId(name)]] = value
    data, gdata = full.createData(), pin.GeometryData(geom)
    pin.forwardKinematics(full, data, config)
    pin.updateGeometryPlacements(full, data, geom, gdata)
    return full, geom, gdata


def link_geometry(full: pin.Model, geom: pin.GeometryModel, link: str) -> int:
    """The index of the collision geometry of ``link`` (the first one on it)."""
    return next(g for g, go in enumerate(geom.geometryObjects) if full.frames[go.parentFrame].name == link)


def coal_contacts(model, q: np.ndarray, skip: np.ndarray | None = None) -> set[tuple[str, str]]:  # noqa: ANN001
    """The pairs of a mag collision model that coal finds in collision at ``q`` with the object and fingers as the
    model holds them: every pair (but those flagged in ``skip`` (P,)) asked on a fresh GeometryData, on the placed
    meshes, with each pair's own security margin (not the model's bounds, filters or cached queries)."""
    robot, geom = model.arm, model.geom_model
    data = pin.GeometryData(geom)
    for k, request in enumerate(data.collisionRequests):
        request.security_margin = model.geom_data.collisionRequests[k].security_margin
    pin.forwardKinematics(robot.model, robot.data, q)
    pin.updateGeometryPlacements(robot.model, robot.data, geom, data)
    return {model._pair_names(k) for k in range(len(geom.collisionPairs))
            if (skip is None or not skip[k]) and pin.computeCollision(geom, data, k)}
