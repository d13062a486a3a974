"""The tables as data, row selection and its errors, the cell spec's hash."""

import dataclasses
import pickle

import pytest

from edgeradar.errors import ConfigError
from edgeradar.experiment import QUICK_SIZES, RunSizes
from edgeradar.experiment.spec import MEASUREMENT_FIELDS, CellSpec, table_rows


def test_the_tables_have_the_papers_rows():
    assert len(table_rows("tensor")) == 9
    points = table_rows("points")
    assert len(points) == 15 and ("mfnet", "none") not in points and points[-1] == ("mfnet", "mfkde")


def test_rows_can_be_narrowed_by_model_and_preprocessing():
    assert table_rows("points", ["mfnet"], ["mfkde", "align"]) == [("mfnet", "align"), ("mfnet", "mfkde")]


@pytest.mark.parametrize("table, models, methods, message", [
    ("tensor", ["pointnet"], None, "unknown model 'pointnet'; expected one of"),
    ("tensor", ["pointpillars"], None, "model 'pointpillars' is not in the paper's tensor table"),
    ("points", None, ["p3dp"], "unknown point preprocessing method 'p3dp'"),
    ("lidar", None, None, "unknown experiment table 'lidar'"),
])
def test_unknown_names_are_refused_by_name(table, models, methods, message):
    with pytest.raises(ConfigError, match=message):
        table_rows(table, models, methods)


def _spec(**changes):
    spec = CellSpec.build("points", "pointpillars", "mfkde", 0, QUICK_SIZES["points"], "/d/train", "/d/test", "abc")
    return dataclasses.replace(spec, **changes)


def _changed(value):
    return (not value) if isinstance(value, bool) else value + 1 if isinstance(value, (int, float)) else value + "x"


def test_the_hash_names_everything_the_cell_depends_on():
    base = _spec()
    assert base.config_hash() == _spec().config_hash()
    for field in dataclasses.fields(CellSpec):
        if field.name in MEASUREMENT_FIELDS:
            continue
        value = "rpfa" if field.name == "model" else _changed(getattr(base, field.name))  # a registered model
        changed = _spec(**{field.name: value})
        assert changed.config_hash() != base.config_hash(), field.name
        assert changed.legacy_config_hash() != base.legacy_config_hash(), field.name
    assert base.folder_name().startswith("points-pointpillars-mfkde-seed0-")


def test_the_benchmark_sizes_are_not_in_the_hash_but_were_in_the_old_one():
    base = _spec()
    for field in MEASUREMENT_FIELDS:
        changed = _spec(**{field: getattr(base, field) + 1})
        assert changed.config_hash() == base.config_hash(), field
        assert changed.legacy_config_hash() != base.legacy_config_hash(), field  # how old folders are found
        assert changed.to_dict() != base.to_dict()  # the cell's record still says how it was timed


def test_the_hash_follows_the_models_revision_past_its_first(monkeypatch):
    from edgeradar.models.pointpillars import PointPillars

    first = _spec().config_hash()
    monkeypatch.setattr(PointPillars, "revision", 2)
    second = _spec().config_hash()
    monkeypatch.setattr(PointPillars, "revision", 3)
    assert len({first, second, _spec().config_hash()}) == 3
    monkeypatch.setattr(PointPillars, "revision", 1)
    assert _spec().config_hash() == first  # caches made before revisions were recorded keep their names


def test_a_spec_pickles_for_other_processes():
    spec = _spec()
    assert pickle.loads(pickle.dumps(spec)) == spec


def test_run_sizes_are_validated():
    with pytest.raises(ConfigError, match="epochs"):
        RunSizes(epochs=0)
