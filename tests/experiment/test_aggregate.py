"""Aggregation across seeds: mean, sample spread, which differences exceed the spread; the claims' verdicts."""

import math

import pytest

from edgeradar.experiment.aggregate import aggregate_rows, best_in_group, exceeds, fps_machines_note, mean, spread
from edgeradar.experiment.paper import check_claims, paper_row
from edgeradar.profile import ens


def test_mean_and_sample_spread():
    assert mean([1.0, 2.0, 6.0]) == pytest.approx(3.0)
    assert spread([1.0, 2.0, 6.0]) == pytest.approx(math.sqrt(((1 - 3) ** 2 + (2 - 3) ** 2 + (6 - 3) ** 2) / 2))


def test_one_seed_has_no_spread_and_an_undefined_seed_no_mean():
    assert spread([4.0]) is None
    assert mean([4.0, None]) is None
    assert spread([4.0, None, 5.0]) is None


@pytest.mark.parametrize("a, sa, b, sb, expected", [
    (60.0, 1.0, 55.0, 2.0, True),     # 5 > 1 + 2
    (60.0, 2.0, 57.0, 1.0, False),    # 3 = 2 + 1: not beyond
    (55.0, 1.0, 60.0, 2.0, True),     # either direction
    (60.0, None, 55.0, 1.0, None),    # one seed: unknown
])
def test_exceeds_compares_the_difference_with_the_sum_of_spreads(a, sa, b, sb, expected):
    assert exceeds(a, sa, b, sb) is expected


def _cell(model, method, seed, bev, measured=False, nds=0.5):
    return {"model": model, "preprocess": method, "seed": seed, "measured": measured, "bev_ap": bev,
            "ap_3d": bev - 5, "ap_adverse": bev - 10, "ap_normal": bev + 1, "nds": nds,
            "fps": 10.0 if measured else None, "params": 1e6 if measured else None,
            "macs": 2e9 if measured else None, "macs_frame": "f" if measured else None,
            "fps_basis": "b" if measured else None}


def _rows():
    cells = [_cell("rtnh", "p3dp", s, bev, measured=s == 0) for s, bev in enumerate((60.0, 62.0, 61.0))]
    cells += [_cell("rtnh", "cfar", s, bev, measured=s == 0) for s, bev in enumerate((50.0, 51.0, 52.0))]
    cells += [_cell("rtnh", "percentile", s, bev, measured=s == 0) for s, bev in enumerate((59.0, 63.0, 61.5))]
    return aggregate_rows(cells, [("rtnh", "cfar"), ("rtnh", "percentile"), ("rtnh", "p3dp")])


def test_rows_follow_the_given_order_with_means_spreads_and_per_seed_values():
    rows = _rows()
    assert [r["preprocess"] for r in rows] == ["cfar", "percentile", "p3dp"]
    p3dp = rows[2]
    assert p3dp["bev_ap"] == pytest.approx(61.0)
    assert p3dp["spread"]["bev_ap"] == pytest.approx(1.0)
    assert [s["seed"] for s in p3dp["per_seed"]] == [0, 1, 2]
    # the bundle's numbers come from the measuring cell: no spread
    assert p3dp["fps"] == 10.0 and p3dp["spread"]["fps"] is None and p3dp["params"] == 1e6


def test_ens_per_seed_uses_that_seeds_accuracy_and_the_rows_counts():
    p3dp = _rows()[2]
    first = p3dp["per_seed"][0]
    assert first["ens"] == pytest.approx(ens(61.0, 50.0, 50.0, 1e6, 2e9))
    assert p3dp["ens"] == pytest.approx(mean([s["ens"] for s in p3dp["per_seed"]]))
    assert p3dp["spread"]["ens"] is not None


def test_differences_say_which_exceed_the_spread():
    rows = _rows()
    p3dp = rows[2]
    assert p3dp["differences"]["cfar"]["bev_ap"]["exceeds_spread"] is True       # 61 vs 51, spreads 1 + 1
    assert p3dp["differences"]["percentile"]["bev_ap"]["exceeds_spread"] is False  # 61 vs 61.17, spread 2
    assert p3dp["differences"]["cfar"]["bev_ap"]["difference"] == pytest.approx(10.0)
    best, beyond = best_in_group(rows, "rtnh", "bev_ap")
    assert best == "percentile" and beyond is False  # the best mean, but within the noise


def test_claims_name_noise_as_not_shown():
    claims = check_claims("tensor", _rows())
    assert claims[0]["claim"].startswith("P3DP beats CA-CFAR, Percentile 5% in bev_ap and ap_3d with RTNH")
    assert claims[0]["details"]["vs cfar, bev_ap"] == "ahead"
    assert claims[0]["details"]["vs percentile, bev_ap"] == "within the spread"
    assert claims[0]["verdict"] == "not shown (within the spread)"


def test_a_claim_with_every_lead_beyond_the_spread_holds_and_one_behind_does_not():
    cells = [_cell("rtnh", "p3dp", s, 70.0 + s, measured=s == 0) for s in range(3)]
    cells += [_cell("rtnh", "cfar", s, 50.0 + s, measured=s == 0) for s in range(3)]
    rows = aggregate_rows(cells, [("rtnh", "cfar"), ("rtnh", "p3dp")])
    assert check_claims("tensor", rows)[0]["verdict"] == "holds"
    rows = aggregate_rows([dict(c, preprocess={"p3dp": "cfar", "cfar": "p3dp"}[c["preprocess"]]) for c in cells],
                          [("rtnh", "cfar"), ("rtnh", "p3dp")])
    assert check_claims("tensor", rows)[0]["verdict"] == "does not hold"


def test_paper_rows_are_the_papers_numbers():
    assert paper_row("radarpillars", "p3dp") == {"bev_ap": 65.86, "ap_3d": 55.69, "fps": 27.29, "ens": 64.43}
    assert paper_row("mfnet", "mfkde") == {"bev_ap": 40.16, "ap_3d": 39.21, "fps": 21.29, "ens": 54.17}
    assert paper_row("mfnet", "none") is None  # the paper prints no such row


def test_rows_timed_apart_are_said_and_rows_timed_alike_are_not():
    here = {"cpus": 2, "runtime_source_sha256": "a"}
    alike = [{"timed_with": here}, {"timed_with": dict(here)}, {"timed_with": None}]   # None: a row not timed
    assert fps_machines_note(alike) is None
    note = fps_machines_note(alike + [{"timed_with": {**here, "cpus": 16}}])
    assert note is not None and "timed on 2 machines or runtimes" in note


def test_a_row_carries_what_timed_its_fps():
    cells = [{**_cell("rtnh", "p3dp", 0, 60.0, measured=True), "timed_with": {"cpus": 2}},
             {**_cell("rtnh", "p3dp", 1, 61.0), "timed_with": None}]
    (row,) = aggregate_rows(cells, [("rtnh", "p3dp")])
    assert row["timed_with"] == {"cpus": 2}
