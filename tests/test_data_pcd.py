"""PCD files read through pypcd4 (files written by pypcd4 and by hand), the Washington /
Restaurant layouts, and unusable views (empty, all-NaN, too small) skipped or refused."""

import logging

import numpy as np
import pytest
from pypcd4 import Encoding, PointCloud

from mvlab.data.pcd import DatasetError, PcdError, load_cloud, read_pcd, unpack_rgb
from mvlab.data.restaurant import RestaurantDataset
from mvlab.data.sources import PcdViews
from mvlab.data.washington import WashingtonDataset

HEADER = """# .PCD v0.7 - Point Cloud Data file format
VERSION 0.7
FIELDS x y z rgb imX imY
SIZE 4 4 4 4 4 4
TYPE F F F F F F
COUNT 1 1 1 1 1 1
WIDTH {n}
HEIGHT 1
VIEWPOINT 0 0 0 1 0 0 0
POINTS {n}
DATA ascii
"""
WASHINGTON_FIELDS = ("x", "y", "z", "rgb", "imX", "imY")


def washington_cloud(rng, n=30, rgb=np.float32):
    """A pypcd4 cloud with Washington's fields, its points, colours and imX column; ``rgb`` is
    the packed colour's type (pypcd4 writes ASCII floats with %.10f, which keeps float32 bits
    of a colour only in the binary encodings; it writes incompressible data as plain binary)."""
    points = rng.normal(0.0, 0.1, (n, 3)).astype(np.float32)
    colors = rng.integers(0, 256, (n, 3)).astype(np.uint8)
    im_x = rng.integers(0, 640, n).astype(np.float32)
    im_y = np.full(n, 240, np.float32)  # one row of pixels: makes binary_compressed compress
    columns = [*points.T, PointCloud.encode_rgb(colors).view(rgb), im_x, im_y]
    types = [np.float32] * 3 + [rgb] + [np.float32] * 2
    cloud = PointCloud.from_points(columns, WASHINGTON_FIELDS, types)
    return cloud, points, colors, im_x


def save(rng, path, n=30, encoding=Encoding.BINARY):
    cloud = washington_cloud(rng, n)[0]
    cloud.save(path, encoding=encoding)


def test_unpack_rgb_by_hand():
    np.testing.assert_array_equal(unpack_rgb(np.array([0x010203, 0xFF8000], dtype=np.uint32)),
                                  [[1, 2, 3], [255, 128, 0]])
    bits = np.array([0x010203], dtype=np.uint32).view(np.float32)
    np.testing.assert_array_equal(unpack_rgb(bits), [[1, 2, 3]])


@pytest.mark.parametrize("encoding", [Encoding.ASCII, Encoding.BINARY, Encoding.BINARY_COMPRESSED])
def test_files_written_by_pypcd4_keep_washington_fields(tmp_path, rng, encoding):
    rgb = np.uint32 if encoding == Encoding.ASCII else np.float32
    cloud, points, colors, im_x = washington_cloud(rng, rgb=rgb)
    path = tmp_path / f"cloud_{encoding.value}.pcd"
    cloud.save(path, encoding=encoding)
    pcd = read_pcd(path)
    assert pcd.fields == WASHINGTON_FIELDS
    assert (pcd.width, pcd.height, pcd.data) == (30, 1, encoding.value)
    atol = 1e-6 if encoding == Encoding.ASCII else 0  # pypcd4 writes ASCII floats with %.10f
    np.testing.assert_allclose(pcd.points(), points, atol=atol)
    np.testing.assert_array_equal(pcd.colors(), colors)
    np.testing.assert_array_equal(pcd.columns["imX"], im_x)


def test_hand_written_organised_binary_with_counts_and_integer_types(tmp_path, rng):
    xyz = rng.normal(size=(6, 3)).astype(np.float32)
    record = np.zeros(6, dtype=[("xyz", "<f4", (3,)), ("rgba", "<u4"), ("label", "<i2"),
                                ("hist", "<f4", (4,))])
    record["xyz"], record["label"] = xyz, np.arange(-3, 3)
    record["rgba"] = [0xFF102030, 0, 0xFFFFFF, 7, 8, 9]
    record["hist"] = rng.random((6, 4))
    head = ("VERSION .7\nFIELDS x y z rgba label hist\nSIZE 4 4 4 4 2 4\nTYPE F F F U I F\n"
            "COUNT 1 1 1 1 1 4\nWIDTH 3\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 6\n"
            "DATA binary\n")
    path = tmp_path / "organised.pcd"
    path.write_bytes(head.encode() + record.tobytes())
    pcd = read_pcd(path)
    assert (pcd.width, pcd.height) == (3, 2)
    assert pcd.columns["hist"].shape == (6, 4) and pcd.columns["label"].dtype == np.int16
    np.testing.assert_array_equal(pcd.points(), xyz)
    np.testing.assert_array_equal(pcd.columns["hist"], record["hist"])
    np.testing.assert_array_equal(pcd.colors()[:3], [[0x10, 0x20, 0x30], [0, 0, 0], [255] * 3])


def test_ascii_integer_rgb_padding_and_nan_points(tmp_path):
    # Current PCL writes a float rgb field as its uint32 value, alpha byte included (exact
    # only if read as an integer); "_" fields are padding; NaN points are dropped by load_cloud.
    path = tmp_path / "pcl.pcd"
    path.write_text(
        HEADER.format(n=3).replace("imX imY", "_ imY")
        + "0.1 0.2 0.3 4294901761 0 5\n"  # 0xFFFF0001: alpha 255, red 255, blue 1
        + "nan nan nan 65280 0 6\n"
        + "0.4 0.5 0.6 3.57331108e-43 0 7\n"  # float bits of 0x0000FF
    )
    pcd = read_pcd(path)
    assert pcd.fields == ("x", "y", "z", "rgb", "_", "imY") and "_" not in pcd.columns
    np.testing.assert_array_equal(pcd.colors(), [[255, 0, 1], [0, 255, 0], [0, 0, 255]])
    points, colors = load_cloud(path)
    np.testing.assert_allclose(points, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], rtol=1e-6)
    np.testing.assert_array_equal(colors, [[255, 0, 1], [0, 0, 255]])


GOOD_ROW = "0.1 0.2 0.3 1e-39 1 2\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (HEADER.format(n=2).replace("WIDTH 2\n", ""), r"bad header: WIDTH: Field required"),
        (HEADER.format(n=2).replace("TYPE F F F F F F", "TYPE F F F F F Q"), r"bad header: TYPE"),
        (HEADER.format(n=2).replace("POINTS 2", "POINTS 3"), r"line 10: bad header: POINTS 3"),
        (HEADER.format(n=2).split("HEIGHT")[0], r"bad header: no DATA line"),
        (HEADER.format(n=2) + GOOD_ROW + "0.1 0.2 0.3 1 2\n",
         r"line 13: cannot parse ascii data: .*requires 6 columns but 5"),
        (HEADER.format(n=3) + GOOD_ROW + GOOD_ROW, r"truncated data: POINTS 3 but 2 points"),
        (HEADER.format(n=2) + GOOD_ROW + "0.1 abc 0.3 1 2 3\n",
         r"line 13: cannot parse ascii data: could not convert string 'abc'"),
    ],
)
def test_bad_ascii_files_name_file_and_line(tmp_path, text, message):
    path = tmp_path / "bad.pcd"
    path.write_text(text)
    with pytest.raises(PcdError, match=r"bad\.pcd.*" + message):
        read_pcd(path)


def test_bad_binary_and_missing_fields(tmp_path, rng):
    path = tmp_path / "cut.pcd"
    save(rng, path, n=10, encoding=Encoding.BINARY)
    raw = path.read_bytes()
    path.write_bytes(raw[:-5])
    with pytest.raises(PcdError, match=r"cut\.pcd: truncated data: POINTS 10 needs 240 bytes"):
        read_pcd(path)
    path.write_bytes(raw + b"\0")
    with pytest.raises(PcdError, match="data past the last point.*found 241"):
        read_pcd(path)
    squeezed = tmp_path / "squeezed.pcd"
    save(rng, squeezed, n=10, encoding=Encoding.BINARY_COMPRESSED)
    squeezed.write_bytes(squeezed.read_bytes()[:-20])
    with pytest.raises(PcdError, match=r"squeezed\.pcd: cannot parse binary_compressed data"):
        read_pcd(squeezed)
    xyz = tmp_path / "xyz.pcd"
    PointCloud.from_xyz_points(np.zeros((2, 3), np.float32)).save(xyz)
    with pytest.raises(PcdError, match=r"xyz\.pcd, line 2: no rgb field"):
        load_cloud(xyz)
    with pytest.raises(PcdError, match="cannot read"):
        read_pcd(tmp_path / "missing.pcd")


def write_washington(root, rng, videos=(1, 2), frames=range(1, 12)):
    for category, instances in (("food_box", (1, 2)), ("apple", (3,))):
        for instance in instances:
            folder = root / category / f"{category}_{instance}"
            folder.mkdir(parents=True)
            (folder / "notes.txt").write_text("ignored")
            for video in videos:
                for frame in frames:
                    save(rng, folder / f"{category}_{instance}_{video}_{frame}.pcd", n=4)


def test_washington_layout_sorting_stride_and_lazy_load(tmp_path, rng):
    write_washington(tmp_path, rng)
    full = WashingtonDataset(tmp_path)
    assert len(full) == 3 * 2 * 11 and full.categories == ("apple", "food_box")
    first = full[0]
    assert (first.category, first.instance_id, first.view_id) == ("apple", "apple_3", "apple_3_1_1")
    assert [s.view_id for s in full][1:3] == ["apple_3_1_2", "apple_3_1_3"]
    assert full[11].view_id == "apple_3_2_1"
    strided = WashingtonDataset(tmp_path, frame_stride=5)
    assert [s.view_id for s in strided][:4] == [
        "apple_3_1_1", "apple_3_1_6", "apple_3_1_11", "apple_3_2_1"
    ]
    assert len(strided) == 3 * 2 * 3
    assert {s.instance_id for s in strided} == {"apple_3", "food_box_1", "food_box_2"}
    points, colors = strided.load(0)
    assert points.shape == (4, 3) and points.dtype == np.float32 and colors.dtype == np.uint8
    with pytest.raises(ValueError, match="frame_stride"):
        WashingtonDataset(tmp_path, frame_stride=0)


def test_washington_bad_roots_and_names(tmp_path, rng):
    with pytest.raises(DatasetError, match=r"does not exist.*<category>_<instance>_<video>"):
        WashingtonDataset(tmp_path / "nowhere")
    (tmp_path / "empty" / "apple").mkdir(parents=True)
    with pytest.raises(DatasetError, match=r"no PCD files under .*empty"):
        WashingtonDataset(tmp_path / "empty")
    root = tmp_path / "wrong"
    (root / "apple" / "pear_1").mkdir(parents=True)
    save(rng, root / "apple" / "pear_1" / "pear_1_1_1.pcd", n=2)
    with pytest.raises(DatasetError, match=r"pear_1_1_1\.pcd does not match"):
        WashingtonDataset(root)
    flat = tmp_path / "flat"
    (flat / "apple").mkdir(parents=True)
    save(rng, flat / "apple" / "apple_1_1_1.pcd", n=2)
    with pytest.raises(DatasetError, match="not at the expected depth"):
        WashingtonDataset(flat)


def test_restaurant_layout(tmp_path, rng):
    for category in ("spoon", "bowl"):
        (tmp_path / category).mkdir()
        for view in (10, 2, 1):
            save(rng, tmp_path / category / f"{category}{view}.pcd", n=3, encoding=Encoding.BINARY)
    dataset = RestaurantDataset(tmp_path)
    assert [s.view_id for s in dataset] == [
        "bowl/bowl1", "bowl/bowl2", "bowl/bowl10", "spoon/spoon1", "spoon/spoon2", "spoon/spoon10"
    ]
    assert all(s.instance_id == s.view_id for s in dataset)
    assert dataset.categories == ("bowl", "spoon")
    assert dataset.load(5)[0].shape == (3, 3)
    save(rng, tmp_path / "stray.pcd", n=3)
    with pytest.raises(DatasetError, match=r"stray\.pcd is not at the expected depth"):
        RestaurantDataset(tmp_path)
    with pytest.raises(DatasetError, match=r"does not exist.*<root>/<category>/<view>\.pcd"):
        RestaurantDataset(tmp_path / "nowhere")


def test_unusable_views_are_skipped_with_a_warning_or_refused_when_strict(tmp_path, rng, caplog):
    write_washington(tmp_path, rng, videos=(1,), frames=range(1, 4))
    folder = tmp_path / "apple" / "apple_3"
    empty = folder / "apple_3_1_4.pcd"
    empty.write_text(HEADER.format(n=0))  # POINTS 0 and no data lines
    nan = folder / "apple_3_1_5.pcd"
    nan.write_text(HEADER.format(n=2) + "nan nan nan 1e-39 1 2\n" * 2)
    small = folder / "apple_3_1_6.pcd"
    save(rng, small, n=2)
    dataset = WashingtonDataset(tmp_path)
    with caplog.at_level(logging.WARNING, logger="mvlab.data.sources"):
        views = PcdViews(dataset, min_points=3)
    assert views.skipped_views == {"empty": 1, "all_nan": 1, "too_small": 1}
    assert len(views) == len(dataset) - 3 == 9
    assert [v.view_id for v in views][:3] == ["apple_3_1_1", "apple_3_1_2", "apple_3_1_3"]
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 3
    assert f"{empty}, line 10: empty view: POINTS 0" in warnings[0]
    assert f"{nan}, line 10: all 2 points are NaN" in warnings[1]
    assert "2 finite points, fewer than dataset.min_points=3" in warnings[2]
    with pytest.raises(PcdError, match=r"apple_3_1_4\.pcd, line 10: empty view"):
        PcdViews(dataset, strict=True)
    assert len(PcdViews(dataset, min_points=2)) == 10  # the 2-point view is usable then
    only_bad = tmp_path / "bad" / "apple" / "apple_1"
    only_bad.mkdir(parents=True)
    (only_bad / "apple_1_1_1.pcd").write_text(HEADER.format(n=0))
    with pytest.raises(DatasetError, match=r"no usable view under .*bad \(1 empty; "):
        PcdViews(WashingtonDataset(tmp_path / "bad"))


def test_the_check_of_unchanged_files_is_cached(tmp_path, rng, caplog, monkeypatch):
    import mvlab.data.sources as sources

    root, cache = tmp_path / "data", tmp_path / "cache"
    write_washington(root, rng, videos=(1,), frames=range(1, 4))
    empty = root / "apple" / "apple_3" / "apple_3_1_4.pcd"
    empty.write_text(HEADER.format(n=0))
    first = PcdViews(WashingtonDataset(root), cache_dir=cache)
    assert len(list((cache / "datasets").glob("pcd-check-*.json"))) == 1

    def no_reading(*args):
        raise AssertionError("a cached check read a file")

    monkeypatch.setattr(sources, "unusable_view", no_reading)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="mvlab.data.sources"):
        again = PcdViews(WashingtonDataset(root), cache_dir=cache)
    assert (again.key, again.skipped_views) == (first.key, {"empty": 1})
    assert [r.getMessage() for r in caplog.records] == [
        f"skipped {empty}, line 10: empty view: POINTS 0"]
    with pytest.raises(PcdError, match=r"apple_3_1_4\.pcd, line 10: empty view"):
        PcdViews(WashingtonDataset(root), strict=True, cache_dir=cache)
    save(rng, empty, n=5)  # the file changed: checked again
    with pytest.raises(AssertionError, match="a cached check read a file"):
        PcdViews(WashingtonDataset(root), cache_dir=cache)
