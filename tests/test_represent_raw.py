"""The raw thumbnails and the protocols need numpy only: they work with PyTorch blocked."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from lookaround.represent.raw import RawCartesian, RawPolar

SRC = Path(__file__).resolve().parents[1] / "src"

WITHOUT_TORCH = """
import json, sys
sys.modules["torch"] = None  # from here on, any import of torch raises ImportError
import numpy as np
import lookaround.represent.raw as raw
from lookaround.registry import build_representation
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
    from lookaround.represent import NetConfig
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
