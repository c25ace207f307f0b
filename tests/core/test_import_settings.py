"""What importing lookaround sets in the environment before numba and torch load."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"

PROBE = """
import json, os
import lookaround
import numba
import numpy as np
from lookaround.match import enhance_contrast
enhance_contrast(np.random.default_rng(0).random((30, 20)), R=4)  # a cached numba kernel
print(json.dumps({"numba": numba.config.CACHE_DIR, "omp": os.environ["OMP_WAIT_POLICY"]}))
"""


def probe(env: dict[str, str]) -> dict[str, str]:
    done = subprocess.run(
        [sys.executable, "-c", PROBE],
        env={**env, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def clean_environment() -> dict[str, str]:
    names = ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "OMP_WAIT_POLICY")
    return {k: v for k, v in os.environ.items() if k not in names}


def test_numba_caches_in_the_users_cache_not_beside_the_installed_sources(tmp_path):
    got = probe({**clean_environment(), "XDG_CACHE_HOME": str(tmp_path)})
    assert got == {"numba": str(tmp_path / "lookaround" / "numba"), "omp": "PASSIVE"}
    cached = list((tmp_path / "lookaround" / "numba").rglob("*.nbi"))
    assert cached  # the kernel's index went there


def test_settings_already_in_the_environment_are_kept(tmp_path):
    env = {
        **clean_environment(),
        "NUMBA_CACHE_DIR": str(tmp_path / "mine"),
        "OMP_WAIT_POLICY": "ACTIVE",
    }
    assert probe(env) == {"numba": str(tmp_path / "mine"), "omp": "ACTIVE"}
