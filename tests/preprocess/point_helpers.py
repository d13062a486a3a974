import numpy as np

from edgeradar_runtime.frames import Frame

from edgeradar.data import point_sequences
from edgeradar.geometry import make_pose
from edgeradar.sim import simulate_points_dataset


def simulated_frames(tmp_path, seed=0, frames=8, sequence=0):
    """All frames of one simulated sequence, oldest first, and the sequence itself."""
    out = tmp_path / f"pts_{seed}"
    if not out.exists():
        simulate_points_dataset(out, sequences=2, frames=frames, seed=seed)
    seq = point_sequences(out)[sequence]
    return [Frame(f.points(), f.pose, f.timestamp) for f in seq.frames], seq


def stack(frames, i, n=5):
    """Frames i, i-1, ..., current first."""
    return frames[i::-1][:n]


def moving_sensor_frames(world_points, n=5, dt=0.1, speed=10.0, yaw_rate=0.2):
    """Frames of a sensor driving a curve and seeing the same static world points."""
    frames = []
    for k in range(n):
        t = k * dt
        yaw = yaw_rate * t
        pose = make_pose(speed * t, 0.5 * speed * yaw_rate * t * t, 0.9, yaw)
        inv = np.linalg.inv(pose)
        local = world_points @ inv[:3, :3].T + inv[:3, 3]
        pts = np.column_stack([local, np.zeros(len(local)), np.zeros(len(local))]).astype(np.float32)
        frames.append(Frame(pts, pose, 100.0 + t))
    return frames[::-1]
