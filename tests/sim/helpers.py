"""Hand-built scene frames for physics tests."""

import numpy as np

from edgeradar.sim.scene import ObjectState, SceneFrame


def frame_with(objects=(), ego_velocity=(0.0, 0.0, 0.0), static_xyz=None, static_rcs=None, height=0.9):
    static_xyz = np.zeros((0, 3)) if static_xyz is None else np.asarray(static_xyz, float)
    static_rcs = np.zeros(0) if static_rcs is None else np.asarray(static_rcs, float)
    return SceneFrame(0.0, np.eye(4), np.asarray(ego_velocity, float), height, tuple(objects), static_xyz,
                      static_rcs, np.array(["pole"] * len(static_rcs)), (), 7.0, 1.75)


def sedan(x, y, yaw=0.0, v=(0.0, 0.0, 0.0), track_id=0):
    box = np.array([x, y, -0.15, 4.5, 1.8, 1.5, yaw])
    return ObjectState("sedan", track_id, box, np.asarray(v, float))
