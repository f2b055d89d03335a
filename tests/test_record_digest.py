"""Digests that name cached content: file bytes and settings, checked against hand cases."""

import hashlib

import pytest

from mvlab.grasp.dataset import DATASET_VERSION, dataset_digest
from mvlab.record.digest import file_digest, settings_digest


def test_file_digest_is_the_first_128_bits_of_sha256(tmp_path):
    path = tmp_path / "abc.bin"
    path.write_bytes(b"abc")  # FIPS 180-2's example message
    assert file_digest(path) == "ba7816bf8f01cfea414140de5dae2223"


def test_settings_digest_hashes_json_with_sorted_keys():
    spelled = '{"a": [1, 2], "b": {"c": 0.5, "d": "x"}}'  # keys sorted, default separators
    expected = hashlib.sha256(spelled.encode()).hexdigest()
    assert settings_digest({"b": {"d": "x", "c": 0.5}, "a": [1, 2]}) == expected[:32]
    assert settings_digest({"a": (1, 2), "b": {"c": 0.5, "d": "x"}}, digits=16) == expected[:16]
    assert settings_digest({"a": [2, 1], "b": {"c": 0.5, "d": "x"}}) != expected[:32]


@pytest.mark.parametrize("value", [float("nan"), object(), {1, 2}])
def test_settings_digest_refuses_values_json_cannot_hold(value):
    with pytest.raises(ValueError, match="must be plain JSON values"):
        settings_digest({"weights": value})


def test_grasp_dataset_digest_includes_the_dataset_version():
    spelled = f'{{"dataset_version": {DATASET_VERSION}, "seed": 0}}'
    assert dataset_digest({"seed": 0}) == hashlib.sha256(spelled.encode()).hexdigest()[:16]
