"""PCD reader/writer and the Washington / Restaurant layouts on files the tests write."""

import numpy as np
import pytest

from mvlab.data.pcd import (
    DatasetError,
    PcdError,
    load_cloud,
    pack_rgb,
    read_pcd,
    unpack_rgb,
    write_pcd,
)
from mvlab.data.restaurant import RestaurantDataset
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


def washington_columns(rng, n=30):
    points = rng.normal(0.0, 0.1, (n, 3)).astype(np.float32)
    colors = rng.integers(0, 256, (n, 3)).astype(np.uint8)
    columns = {
        "x": points[:, 0], "y": points[:, 1], "z": points[:, 2], "rgb": pack_rgb(colors),
        "imX": rng.integers(0, 640, n).astype(np.float32),
        "imY": rng.integers(0, 480, n).astype(np.float32),
    }
    return columns, points, colors


def test_rgb_packing_by_hand():
    packed = pack_rgb(np.array([[1, 2, 3], [255, 128, 0]], dtype=np.uint8))
    np.testing.assert_array_equal(packed.view(np.uint32), [0x010203, 0xFF8000])
    np.testing.assert_array_equal(unpack_rgb(np.array([0x010203], dtype=np.uint32)), [[1, 2, 3]])


@pytest.mark.parametrize("data", ["ascii", "binary"])
def test_round_trip_washington_fields(tmp_path, rng, data):
    columns, points, colors = washington_columns(rng)
    path = tmp_path / f"cloud_{data}.pcd"
    write_pcd(path, columns, data=data)
    pcd = read_pcd(path)
    assert [f.name for f in pcd.fields] == ["x", "y", "z", "rgb", "imX", "imY"]
    assert (pcd.width, pcd.height, pcd.data) == (30, 1, data)
    np.testing.assert_array_equal(pcd.points(), points)
    np.testing.assert_array_equal(pcd.colors(), colors)
    np.testing.assert_array_equal(pcd.columns["imX"], columns["imX"])


def test_mixed_types_counts_and_organised_binary(tmp_path, rng):
    columns = {
        "x": rng.normal(size=6), "y": rng.normal(size=6), "z": rng.normal(size=6),
        "rgba": np.array([0x102030, 0, 0xFFFFFF, 7, 8, 9], dtype=np.uint32),
        "label": np.arange(-3, 3, dtype=np.int16),
        "hist": rng.random((6, 4)).astype(np.float32),
    }
    for data in ("ascii", "binary"):
        path = tmp_path / f"mixed_{data}.pcd"
        write_pcd(path, columns, data=data, height=2)
        pcd = read_pcd(path)
        assert (pcd.width, pcd.height) == (3, 2)
        assert pcd.columns["hist"].shape == (6, 4) and pcd.columns["label"].dtype == np.int16
        np.testing.assert_array_equal(pcd.columns["x"], columns["x"])
        np.testing.assert_array_equal(pcd.columns["hist"], columns["hist"])
        np.testing.assert_array_equal(pcd.colors()[0], [0x10, 0x20, 0x30])


def test_ascii_integer_rgb_and_padding_and_nan_points(tmp_path):
    # Current PCL writes a float rgb field as its uint32 value; "_" fields are padding;
    # NaN points (invalid pixels) are dropped by load_cloud.
    path = tmp_path / "pcl.pcd"
    path.write_text(
        HEADER.format(n=3).replace("imX imY", "_ imY")
        + "0.1 0.2 0.3 16711680 0 5\n"
        + "nan nan nan 65280 0 6\n"
        + "0.4 0.5 0.6 3.57331108e-43 0 7\n"  # float bits of 0x0000FF
    )
    pcd = read_pcd(path)
    assert "_" not in pcd.columns
    np.testing.assert_array_equal(pcd.colors(), [[255, 0, 0], [0, 255, 0], [0, 0, 255]])
    points, colors = load_cloud(path)
    np.testing.assert_allclose(points, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], rtol=1e-6)
    np.testing.assert_array_equal(colors, [[255, 0, 0], [0, 0, 255]])


GOOD_ROW = "0.1 0.2 0.3 1e-39 1 2\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (HEADER.format(n=2).replace("VERSION 0.7\n", ""), r"line 2: bad header: expected VERSION"),
        (HEADER.format(n=2).replace("SIZE 4 4 4 4 4 4", "SIZE 4 4 4 4 4"),
         r"line 4: wrong field count: SIZE lists 5 entries for 6 FIELDS"),
        (HEADER.format(n=2).replace("TYPE F F F F F F", "TYPE F F F F F Q"), r"line 5: bad header"),
        (HEADER.format(n=2).replace("POINTS 2", "POINTS 3"), r"line 10: bad header: POINTS 3"),
        (HEADER.format(n=2).replace("DATA ascii", "DATA binary_compressed"),
         r"line 11: unsupported DATA binary_compressed"),
        (HEADER.format(n=2).split("HEIGHT")[0], r"line 7: bad header: ends before HEIGHT"),
        (HEADER.format(n=2) + GOOD_ROW + "0.1 0.2 0.3 1 2\n",
         r"line 13: wrong field count: expected 6 values"),
        (HEADER.format(n=3) + GOOD_ROW + GOOD_ROW,
         r"truncated data: POINTS 3 but only 2 data lines \(file ends at line 13\)"),
        (HEADER.format(n=1) + GOOD_ROW + GOOD_ROW, r"line 13: more data lines than POINTS 1"),
        (HEADER.format(n=2) + GOOD_ROW + "0.1 abc 0.3 1 2 3\n",
         r"line 13: cannot parse field 'y'"),
    ],
)
def test_bad_ascii_files_name_file_and_line(tmp_path, text, message):
    path = tmp_path / "bad.pcd"
    path.write_text(text)
    with pytest.raises(PcdError, match=r"bad\.pcd.*" + message):
        read_pcd(path)


def test_bad_binary_and_missing_fields(tmp_path, rng):
    columns, _, _ = washington_columns(rng, n=10)
    path = tmp_path / "cut.pcd"
    write_pcd(path, columns, data="binary")
    raw = path.read_bytes()
    path.write_bytes(raw[:-5])
    with pytest.raises(PcdError, match=r"cut\.pcd: truncated data: POINTS 10 needs 240 bytes"):
        read_pcd(path)
    path.write_bytes(raw + b"\0")
    with pytest.raises(PcdError, match="1 bytes after the last of 10 points"):
        read_pcd(path)
    xyz = tmp_path / "xyz.pcd"
    write_pcd(xyz, {"x": np.zeros(2), "y": np.zeros(2), "z": np.zeros(2)})
    with pytest.raises(PcdError, match=r"xyz\.pcd: no rgb field"):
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
                    columns, _, _ = washington_columns(rng, n=4)
                    write_pcd(folder / f"{category}_{instance}_{video}_{frame}.pcd", columns)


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
    write_pcd(root / "apple" / "pear_1" / "pear_1_1_1.pcd", washington_columns(rng, 2)[0])
    with pytest.raises(DatasetError, match=r"pear_1_1_1\.pcd does not match"):
        WashingtonDataset(root)
    flat = tmp_path / "flat"
    (flat / "apple").mkdir(parents=True)
    write_pcd(flat / "apple" / "apple_1_1_1.pcd", washington_columns(rng, 2)[0])
    with pytest.raises(DatasetError, match="not at the expected depth"):
        WashingtonDataset(flat)


def test_restaurant_layout(tmp_path, rng):
    for category in ("spoon", "bowl"):
        (tmp_path / category).mkdir()
        for view in (10, 2, 1):
            write_pcd(tmp_path / category / f"{category}{view}.pcd",
                      washington_columns(rng, 3)[0], data="binary")
    dataset = RestaurantDataset(tmp_path)
    assert [s.view_id for s in dataset] == [
        "bowl/bowl1", "bowl/bowl2", "bowl/bowl10", "spoon/spoon1", "spoon/spoon2", "spoon/spoon10"
    ]
    assert all(s.instance_id == s.view_id for s in dataset)
    assert dataset.categories == ("bowl", "spoon")
    assert dataset.load(5)[0].shape == (3, 3)
    write_pcd(tmp_path / "stray.pcd", washington_columns(rng, 3)[0])
    with pytest.raises(DatasetError, match=r"stray\.pcd is not at the expected depth"):
        RestaurantDataset(tmp_path)
    with pytest.raises(DatasetError, match=r"does not exist.*<root>/<category>/<view>\.pcd"):
        RestaurantDataset(tmp_path / "nowhere")
