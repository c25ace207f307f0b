"""The raw thumbnails and the protocols need numpy only: they work with PyTorch blocked."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from reference import patch_normalise_loop

from lookaround.core.errors import InputError
from lookaround.represent.raw import RawCartesian, RawPolar, area_resize, patch_normalise
from lookaround.represent.registry import build_representation

SRC = Path(__file__).resolve().parents[2] / "src"

WITHOUT_TORCH = """
import json, sys
sys.modules["torch"] = None  # from here on, any import of torch raises ImportError
import numpy as np
import lookaround.represent.raw as raw
from lookaround.represent.registry import build_representation
from lookaround.represent import Representation, ScanSequence

scans = np.random.default_rng(0).random((3, 40, 48), dtype=np.float32)
out = {
    "polar": raw.RawPolar((8, 8)).embed(scans).tolist(),
    "cartesian": raw.RawCartesian(range_resolution=0.5, thumbnail=8).embed(scans).tolist(),
    "registry": build_representation("raw-polar", thumbnail=(8, 8)).embed(scans).tolist(),
    "registry_cartesian": build_representation(
        "raw-cartesian", range_resolution=0.5, thumbnail=8
    ).embed(scans).tolist(),
}
try:
    from lookaround.represent import EmbeddingNet  # needs PyTorch (NetConfig no longer does)
    out["network"] = "imported"
except ImportError:
    out["network"] = "ImportError"
out["modules"] = sorted(name for name, module in sys.modules.items() if module is not None)
print(json.dumps(out))
"""


def test_raw_representations_and_registry_work_without_torch():
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    done = subprocess.run(
        [sys.executable, "-c", WITHOUT_TORCH], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout)
    assert out["network"] == "ImportError"  # torch really was unavailable
    imported_torch = [m for m in out["modules"] if m == "torch" or m.startswith("torch.")]
    assert imported_torch == []
    assert "lookaround.represent.models" not in out["modules"]
    scans = np.random.default_rng(0).random((3, 40, 48), dtype=np.float32)
    polar = RawPolar((8, 8)).embed(scans)
    cartesian = RawCartesian(range_resolution=0.5, thumbnail=8).embed(scans)
    np.testing.assert_array_equal(np.asarray(out["polar"], np.float32), polar)
    np.testing.assert_array_equal(np.asarray(out["registry"], np.float32), polar)
    np.testing.assert_array_equal(np.asarray(out["cartesian"], np.float32), cartesian)
    np.testing.assert_array_equal(np.asarray(out["registry_cartesian"], np.float32), cartesian)
    assert polar.shape == cartesian.shape == (3, 64)


# --- patch normalisation ------------------------------------------------------------------

images_strategy = arrays(
    np.float32,
    st.tuples(st.integers(1, 3), st.integers(1, 21), st.integers(1, 21)),
    elements=st.floats(0, 1, width=32),
)


@settings(max_examples=80, deadline=None)
@given(images=images_strategy, size=st.integers(1, 9))
def test_patch_normalise_equals_the_per_patch_loop(images, size):
    np.testing.assert_allclose(
        patch_normalise(images, size), patch_normalise_loop(images, size), rtol=1e-5, atol=1e-5
    )


def test_patch_normalise_known_answer_and_edge_patches():
    image = np.zeros((1, 3, 5), np.float32)
    image[0, :2, :2] = [[0.0, 1.0], [0.0, 1.0]]  # patch (0, 0): mean 0.5, std 0.5
    image[0, :2, 2:4] = 0.25  # patch (0, 1): flat -> 0
    image[0, :2, 4] = [0.1, 0.3]  # the 2 x 1 remainder column: mean 0.2, std 0.1
    image[0, 2, :] = [0.0, 0.0, 0.5, 0.7, 0.9]  # the last row: patches 1 x 2, 1 x 2, 1 x 1
    expected = np.array(
        [[-1.0, 1.0, 0.0, 0.0, -1.0], [-1.0, 1.0, 0.0, 0.0, 1.0], [0.0, 0.0, -1.0, 1.0, 0.0]]
    )
    np.testing.assert_allclose(patch_normalise(image, 2)[0], expected, atol=1e-5)


@settings(max_examples=40, deadline=None)
@given(
    images=arrays(np.float32, (2, 16, 24), elements=st.floats(0, 1, width=32)),
    scale=arrays(np.float64, (2, 2, 3), elements=st.floats(0.05, 20)),
    offset=arrays(np.float64, (2, 2, 3), elements=st.floats(-5, 5)),
)
def test_each_patch_is_invariant_to_an_affine_change_of_its_own_intensities(images, scale, offset):
    """P = 8 on 16 x 24: a 2 x 3 grid of patches; each gets its own a x + b, a > 0."""

    def per_patch(values: np.ndarray) -> np.ndarray:
        return np.repeat(np.repeat(values, 8, axis=1), 8, axis=2)

    changed = images * per_patch(scale) + per_patch(offset)
    a, b = patch_normalise(images, 8), patch_normalise(changed, 8)
    patch_std = images.reshape(2, 2, 8, 3, 8).std(axis=(2, 4))
    nearly_flat = per_patch(patch_std < 1e-4)  # may cross the flat threshold when scaled
    np.testing.assert_allclose(np.where(nearly_flat, 0, b), np.where(nearly_flat, 0, a),
                               atol=1e-3)  # fmt: skip


def test_patch_normalised_patches_have_zero_mean_unit_std_and_flat_ones_are_zero():
    rng = np.random.default_rng(1)
    images = rng.random((4, 32, 40), dtype=np.float32)
    images[:, 8:16, 16:24] = 0.3  # one flat patch per image
    images[:, :, 32:] = 0.0  # a flat band beyond the "range"
    out = patch_normalise(images, 8)
    assert out.shape == images.shape and out.dtype == np.float32
    patches = out.reshape(4, 4, 8, 5, 8).transpose(0, 1, 3, 2, 4).reshape(4, 4, 5, 64)
    flat = np.zeros((4, 5), bool)
    flat[1, 2] = flat[:, 4] = True
    np.testing.assert_array_equal(patches[:, flat], 0.0)
    np.testing.assert_allclose(patches[:, ~flat].mean(axis=-1), 0.0, atol=1e-6)
    np.testing.assert_allclose(patches[:, ~flat].std(axis=-1), 1.0, rtol=1e-5)


def test_raw_polar_with_patches_is_the_normalised_patch_normalised_thumbnail():
    scans = np.random.default_rng(2).random((3, 64, 96), dtype=np.float32)
    thumbs = area_resize(scans, (16, 24))
    expected = patch_normalise_loop(thumbs, 4).reshape(3, -1)
    expected = expected - expected.mean(axis=1, keepdims=True)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    rep = RawPolar((16, 24), patch_size=4)
    np.testing.assert_allclose(rep.embed(scans), expected, atol=1e-6)
    off = RawPolar((16, 24), patch_normalise=False)
    assert rep.key == "raw-polar-16x24-pn4" and off.key == "raw-polar-16x24"  # off: as before
    assert RawPolar((16, 24)).key == "raw-polar-16x24-pn8"  # on by default, P = 8
    assert not np.allclose(off.embed(scans), rep.embed(scans), atol=1e-3)


def test_raw_cartesian_is_the_normalised_patch_normalised_cartesian_thumbnail():
    scans = np.random.default_rng(3).random((2, 40, 48), dtype=np.float32)
    on = RawCartesian(range_resolution=0.5, thumbnail=16, patch_size=4)
    off = RawCartesian(range_resolution=0.5, thumbnail=16, patch_normalise=False)
    assert on.key != off.key and on.key.endswith("-pn4") and "pn" not in off.key
    thumbs = off.thumbnails(scans)
    assert thumbs.shape == (2, 16, 16) and (thumbs[:, 0, 0] == 0).all()  # corner: no range
    expected = patch_normalise_loop(thumbs, 4).reshape(2, -1)
    expected = expected - expected.mean(axis=1, keepdims=True)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(on.embed(scans), expected, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    scans=arrays(np.float32, (2, 32, 24), elements=st.floats(0, 1, width=32)),
    patches=st.integers(-3, 3),
)
def test_raw_polar_turn_by_whole_patches_shifts_the_descriptor_circularly(scans, patches):
    """n_az = 32, thumbnail 16 rows, P = 4: a turn by 8 azimuths per patch row shifts the
    thumbnail by one patch (4 rows), so the descriptor's rows shift by 4 rows of 12."""
    rep = RawPolar((16, 12), patch_size=4)
    turned = np.roll(scans, 8 * patches, axis=1)
    expected = np.roll(rep.embed(scans).reshape(2, 16, 12), 4 * patches, axis=1).reshape(2, -1)
    np.testing.assert_allclose(rep.embed(turned), expected, atol=1e-5)


def test_raw_polar_turn_by_part_of_a_patch_is_not_a_shift():
    scans = np.random.default_rng(4).random((1, 32, 24), dtype=np.float32)
    rep = RawPolar((16, 12), patch_size=4)
    turned = rep.embed(np.roll(scans, 2, axis=1))  # one thumbnail row: half a patch
    shifted = np.roll(rep.embed(scans).reshape(1, 16, 12), 1, axis=1).reshape(1, -1)
    assert np.abs(turned - shifted).max() > 0.01


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"patch_size": 0}, "patch_size must be >= 1"),
        ({"patch_size": 2.5}, "patch_size must be a whole number"),
        ({"patch_size": True}, "patch_size must be a whole number"),
        ({"patch_normalise": "yes"}, "patch_normalise must be true or false"),
    ],
)
def test_bad_patch_options_are_refused(options, message):
    for name in ("raw-polar", "raw-cartesian"):
        with pytest.raises(InputError, match=message):
            build_representation(name, range_resolution=0.5, **options)
