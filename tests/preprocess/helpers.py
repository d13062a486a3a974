import numpy as np

from edgeradar.data.axes import RadarAxes
from edgeradar.sim import SceneModel, SequenceScene, TensorRenderer, weather_model
from edgeradar.sim.dataset import frame_rng, scene_rng

SMALL = (16, 64, 27, 9)
MEDIUM = (16, 128, 53, 19)


def simulated_tensor(seed: int, shape=SMALL, weather="normal"):
    axes = RadarAxes.uniform(shape)
    frame = SequenceScene(SceneModel(), 1, scene_rng(seed, 0)).frame(0)
    drae, _ = TensorRenderer(axes).render(frame, weather_model(weather), frame_rng(seed, 0, 0))
    return drae, axes, frame


def assert_same_points(got: np.ndarray, want: np.ndarray, rtol: float = 1e-4, max_tie_mismatch: int = 0):
    """Same selected cells (coordinates within 1e-4 m) and features within ``rtol`` relative.

    ``max_tie_mismatch`` allows that many cells to differ (ties at a ranking threshold).
    """
    assert got.shape[1] == want.shape[1]
    from scipy.spatial import cKDTree

    def unmatched(a, b):
        if len(b) == 0:
            return len(a)
        dist, _ = cKDTree(b[:, :3]).query(a[:, :3])
        return int(np.sum(dist > 1e-3))

    differ = unmatched(got, want) + unmatched(want, got)
    assert differ <= 2 * max_tie_mismatch, f"{differ} cells differ"
    if max_tie_mismatch == 0:
        assert got.shape == want.shape
        np.testing.assert_allclose(got[:, :3], want[:, :3], atol=1e-4)
        np.testing.assert_allclose(got[:, 3], want[:, 3], rtol=rtol)
        np.testing.assert_allclose(got[:, 4], want[:, 4], rtol=rtol, atol=1e-4)
        if got.shape[1] > 5:
            scale = np.abs(want[:, 5]).max() + 1e-12
            np.testing.assert_allclose(got[:, 5], want[:, 5], atol=rtol * scale)
