"""The graspability screen of clear_table objects on real library meshes."""

from analysis.graspable import bound_line, footprint, object_rows, screen


def test_plates_are_too_wide_combs_too_thin_lemons_fine() -> None:
    assert screen(*footprint("plate", 6, 0)) == "too wide"
    assert screen(*footprint("comb", 6, 0)) == "too thin"
    width, thickness = footprint("lemon", 6, 0)
    assert screen(width, thickness) == "ok" and 0.03 < width < 0.1 and thickness > 0.03


def test_the_bound_counts_cleared_objects_among_the_graspable_ones() -> None:
    summary = {"rounds": [{"round": 0, "objects": [
        {"instance": "plate_6", "basket": None}, {"instance": "lemon_6", "basket": "left"},
        {"instance": "comb_6", "basket": "right"}, {"instance": "lemon_7", "basket": None}]}]}
    rows = object_rows(summary, seed=0)
    assert list(rows["screen"]) == ["too wide", "ok", "too thin", "ok"]
    assert bound_line(rows) == ("4 objects, 2 screened out (1 of them cleared anyway); "
                                "cleared 1 of the other 2")
