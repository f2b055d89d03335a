"""The graspability table of clear_table runs on real library meshes."""

from analysis.graspable import bound_line, object_rows


def test_the_bound_counts_cleared_objects_among_the_graspable_ones() -> None:
    summary = {"rounds": [{"round": 0, "objects": [
        {"instance": "plate_6", "basket": None}, {"instance": "lemon_6", "basket": "left"},
        {"instance": "comb_6", "basket": "right"}, {"instance": "lemon_7", "basket": None}]}]}
    rows = object_rows(summary, seed=0, stroke_m=0.14)
    assert list(rows["screen"]) == ["too wide", "ok", "too thin", "ok"]
    assert bound_line(rows) == ("4 objects, 2 screened out (1 of them cleared anyway); "
                                "cleared 1 of the other 2")
