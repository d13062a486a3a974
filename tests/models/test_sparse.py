"""The sparse 3-D convolutions against their dense definition, and RTNH-style on them."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from edgeradar.errors import CheckpointError
from edgeradar.geometry import PAPER_ROI
from edgeradar.models import GridConfig, build_model
from edgeradar.models.features import TENSOR_FEATURES
from edgeradar.models.sparse import (SparseConvBlock, SparseToBEV, SparseVolume, dense_reference, kernel_matrix,
                                     sparse_conv3d, strided_sites)
from edgeradar.train.checkpoint import model_from_checkpoint

SHAPE = (2, 7, 9, 11)  # odd sizes: the last strided output row reads the padding


def _volume(n=60, channels=3, seed=0, shape=SHAPE):
    """Random distinct sites (the grid's corners and faces included) in ascending linear order."""
    rng = np.random.default_rng(seed)
    cells = int(np.prod(shape))
    picked = np.sort(np.concatenate([[0, cells - 1], rng.choice(np.arange(1, cells - 1), n - 2, replace=False)]))
    b, z, y, x = np.unravel_index(picked, shape)
    coords = torch.as_tensor(np.stack([b, z, y, x], axis=1), dtype=torch.int64)
    return SparseVolume(coords, torch.randn(n, channels, generator=torch.Generator().manual_seed(seed)), shape)


def _mask(volume):
    dense = volume.with_feats(torch.ones(len(volume.coords), 1)).dense()
    return dense[:, 0] > 0


@pytest.mark.parametrize("stride", [1, 2])
def test_sparse_conv_equals_dense_conv3d_at_its_sites_and_keeps_the_rest_empty(stride):
    volume = _volume()
    weight = torch.randn(5, 3, 3, 3, 3)
    out = volume if stride == 1 else strided_sites(volume, stride)
    got = out.with_feats(sparse_conv3d(volume, kernel_matrix(weight), out, stride)).dense()
    dense = F.conv3d(volume.dense(), weight, stride=stride, padding=1)
    sites = _mask(out)
    assert got.shape == dense.shape and sites.sum() == len(out.coords)
    if stride != 1:  # each input reaches at most 8 outputs of a stride-2 window (a submanifold one keeps its sites)
        assert len(volume.coords) < len(out.coords) < len(volume.coords) * 8
    torch.testing.assert_close(got.permute(0, 2, 3, 4, 1)[sites], dense.permute(0, 2, 3, 4, 1)[sites],
                               rtol=1e-5, atol=1e-5)
    assert torch.count_nonzero(got.permute(0, 2, 3, 4, 1)[~sites]) == 0


def test_strided_sites_are_the_outputs_whose_window_holds_an_active_input():
    volume = _volume(n=25, seed=3)
    out = strided_sites(volume, 2)
    expected = F.max_pool3d(_mask(volume).unsqueeze(1).float(), 3, stride=2, padding=1)[:, 0] > 0
    assert out.shape == (2, 4, 5, 6)
    assert torch.equal(_mask(out), expected) and len(out.coords) > len(volume.coords)
    linear = out.linear()
    assert torch.all(linear[1:] > linear[:-1])  # ascending, distinct: the order the next look-up assumes


def test_sparse_blocks_match_the_dense_masked_network():
    torch.manual_seed(0)
    volume = _volume(n=80, channels=4, seed=1)
    blocks = torch.nn.Sequential(SparseConvBlock(4, 6, 2), SparseConvBlock(6, 6, 1))
    to_bev = SparseToBEV(6, 4)
    for m, shift in ((blocks[0], 0.5), (blocks[1], 0.5), (to_bev, 0.01)):  # statistics that test the folded norm
        m.norm.running_mean.uniform_(-shift, shift)
        m.norm.running_var.uniform_(0.5, 2.0)
        m.norm.weight.data.uniform_(0.5, 1.5)
        m.norm.bias.data.uniform_(-shift, 2 * shift)
    blocks.eval(), to_bev.eval()
    with torch.no_grad():
        sparse_out = blocks(volume)
        bev = to_bev(sparse_out)
        ref_bev, ref_feats, ref_mask = dense_reference(volume, list(blocks), to_bev)
    assert torch.equal(_mask(sparse_out), ref_mask[:, 0] > 0)
    torch.testing.assert_close(sparse_out.dense(), ref_feats, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(bev, ref_bev, rtol=1e-5, atol=1e-5)
    assert bev.shape == (2, 6, 5, 6) and bev.abs().sum() > 0


def _rtnh():
    torch.manual_seed(0)
    return build_model("rtnh", {"voxel_channels": 8, "channels": [8, 16, 16], "upsample_channels": 16},
                       TENSOR_FEATURES, None, GridConfig(max_pillars=1500), PAPER_ROI).eval()


def _frame(n, seed):
    rng = np.random.default_rng(seed)
    return torch.as_tensor(np.column_stack([rng.uniform(1, 70, n), rng.uniform(-15, 15, n), rng.uniform(-1.5, 3, n),
                                            np.abs(rng.normal(size=n)) * 1e12, rng.normal(size=n)]).astype(np.float32))


def test_rtnh_frames_in_a_batch_see_only_their_own_voxels():
    model = _rtnh()
    a, b = _frame(400, 0), _frame(250, 1)
    ones = lambda p: torch.ones(len(p), dtype=torch.bool)  # noqa: E731
    with torch.no_grad():
        batched = model.forward_batch([a, b], [ones(a), ones(b)])
        alone = [model(p, ones(p)) for p in (a, b)]
    for i, single in enumerate(alone):
        for got, want in zip(batched, single[:3]):
            torch.testing.assert_close(got[i], want, rtol=1e-4, atol=1e-4)
    assert not torch.allclose(alone[0][0], alone[1][0])


def test_rtnh_runs_a_frame_without_voxels():
    model = _rtnh()
    empty = _frame(10, 2)
    with torch.no_grad():
        cls, box, direction, dropped = model(empty, torch.zeros(len(empty), dtype=torch.bool))
        with_points = model(empty, torch.ones(len(empty), dtype=torch.bool))[0]
    assert torch.isfinite(cls).all() and torch.isfinite(box).all() and cls.shape == with_points.shape
    assert not torch.equal(cls, with_points)


@pytest.mark.parametrize("entry", [{"revision": 1}, {}])  # no revision: written before revisions were recorded
def test_a_checkpoint_of_the_dense_revision_is_refused_with_what_to_do(entry):
    model = _rtnh()
    ckpt = {"model": {**model.describe(), **entry, "feature_stats": None, "roi": PAPER_ROI.to_dict()},
            "state_dict": model.state_dict()}
    if not entry:
        del ckpt["model"]["revision"]
    assert model.describe()["revision"] == 2
    with pytest.raises(CheckpointError, match=r"old.pt: model 'rtnh' is revision 1; this edgeradar builds revision 2 "
                                              r"\(sparse 3-D convolutions; revision 1 ran dense .*\): retrain it"):
        model_from_checkpoint(ckpt, "old.pt")
    ckpt["model"]["revision"] = 2
    assert model_from_checkpoint(ckpt, "new.pt").revision == 2


def test_rtnh_voxels_are_the_occupied_cells_with_the_mean_of_their_points():
    model = _rtnh()
    pts = _frame(600, 3)
    pts[:5, 0] = -3.0  # off the grid: no voxel, no weight
    mask = torch.ones(len(pts), dtype=torch.bool)
    mask[5:20] = False
    with torch.no_grad():
        volume, _ = model.encode(pts, mask)
        xyz = pts[:, :3].numpy()
        idx = np.floor((xyz - model.origin.numpy()) / model.size).astype(int)
        inside = mask.numpy() & np.all((idx >= 0) & (idx < [model.nx, model.ny, model.nz]), axis=1)
        cells, inverse = np.unique(idx[inside][:, ::-1], axis=0, return_inverse=True)  # (z, y, x), ascending
        per_point = torch.cat([model.encoder(pts), pts[:, :3] - ((torch.as_tensor(idx) + 0.5) * model.size
                                                                  + model.origin)], dim=1)[inside].numpy()
        means = np.stack([per_point[inverse.ravel() == k].mean(axis=0) for k in range(len(cells))])
        expected = model.voxel_fc(torch.as_tensor(means, dtype=torch.float32))
    assert len(cells) > 400 and volume.shape == (1, model.nz, model.ny, model.nx)
    assert np.array_equal(volume.coords.numpy(), np.column_stack([np.zeros(len(cells), int), cells]))
    torch.testing.assert_close(volume.feats, expected, rtol=1e-4, atol=1e-4)


def test_a_checkpoint_naming_no_known_model_is_a_checkpoint_error():
    with pytest.raises(CheckpointError, match="x.pt: unknown model 'yolo'"):
        model_from_checkpoint({"model": {"name": "yolo"}, "state_dict": {}}, "x.pt")


def test_the_profilers_capacity_label_says_when_the_capacity_is_no_bound():
    from edgeradar.profile.candidates import _capacity_label

    grid = GridConfig(max_pillars=1500)
    assert _capacity_label(grid, "pointpillars") == "capacity: 1500 pillars x 32 points"
    assert _capacity_label(grid, "rtnh").startswith("capacity: 1500 pillars x 32 points (not a bound for rtnh: its "
                                                    "voxels are not capped by max_pillars")
