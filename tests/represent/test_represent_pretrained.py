"""The networks that ship trained: their files match their cards, they load without the
training extra's other parts, and on real Oxford scans kRadar's descriptor does not move
when the scan is turned round while vanilla's does."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from represent_helpers import oxford_scans

from lookaround.core.errors import InputError
from lookaround.represent.pretrained import (
    CARDS,
    file_sha256,
    load_pretrained,
    model_cards,
    weights_folder,
)
from lookaround.represent.registry import REPRESENTATIONS, build_representation

SHIPPED = ("kradar-pretrained", "vanilla-pretrained")


def test_every_shipped_network_is_registered_and_has_a_card():
    cards = model_cards()
    assert set(cards) == set(SHIPPED)
    assert set(SHIPPED) == {n for n, info in REPRESENTATIONS.items() if info.pretrained}
    for name, card in cards.items():
        assert card.variant == name.removesuffix("-pretrained") == card.config["variant"]
        assert card.file_sha256 == file_sha256(weights_folder() / card.file)
        v = card.validation
        assert v["epoch"] > 0, f"{name}: the chosen checkpoint is its untrained start"
        assert v["recall_at_1"] - v["start_recall_at_1"] > v["gain_se"] > 0
        assert card.data["dataset"]["simulation"]["seed"] != 0, "trained on the demo's city"
        assert (weights_folder() / card.file).stat().st_size < 8 * 2**20


def test_the_shipped_weights_are_their_cards_model():
    for name, card in model_cards().items():
        net = load_pretrained(name)
        assert net.config.to_dict() == card.config
        assert not net.training


def test_weights_name_the_shipped_networks():
    a = build_representation("kradar", weights="pretrained")
    b = build_representation("kradar-pretrained")
    assert a.key == b.key and a.dim == b.dim
    with pytest.raises(InputError, match="weights: 'fft-vlad' has no shipped weights"):
        build_representation("fft-vlad", weights="pretrained")
    with pytest.raises(InputError, match="weights: 'kradar' has no shipped weights 'imagenet'"):
        build_representation("kradar", weights="imagenet")


def test_a_card_that_names_other_bytes_is_refused(tmp_path):
    card = model_cards()["kradar-pretrained"]
    (tmp_path / card.file).write_bytes((weights_folder() / card.file).read_bytes())
    cards = json.loads((weights_folder() / CARDS).read_text())
    cards["kradar-pretrained"]["file_sha256"] = "0" * 64
    (tmp_path / CARDS).write_text(json.dumps(cards))
    with pytest.raises(InputError, match=f"{tmp_path / card.file}: its SHA-256"):
        load_pretrained("kradar-pretrained", tmp_path)


def test_the_shipped_networks_load_without_the_training_extras():
    """Only PyTorch and safetensors: pytorch-metric-learning, faiss and tqdm are blocked."""
    code = (
        "import sys\n"
        "for m in ('pytorch_metric_learning', 'faiss', 'tqdm'): sys.modules[m] = None\n"
        "import numpy as np\n"
        "from lookaround.represent.registry import build_representation\n"
        "for name in ('kradar-pretrained', 'vanilla-pretrained'):\n"
        "    r = build_representation(name)\n"
        "    e = r.embed(np.zeros((2, 96, 128), np.float32))\n"
        "    print(name, e.shape)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "kradar-pretrained (2, 512)" in done.stdout
    assert "vanilla-pretrained (2, 512)" in done.stdout


def test_on_real_oxford_scans_kradar_ignores_a_half_turn_and_vanilla_does_not():
    """Oxford scans (400 azimuths) turned by 200 rows, half a turn: 48 of kRadar's 96 input
    rows, a multiple of its total stride, so its descriptor must not move; vanilla's must
    move by more than the distance between two scans 0.25 s apart."""
    scans = oxford_scans(4)
    turned = np.roll(scans, 200, axis=1)
    kradar = build_representation("kradar-pretrained")
    vanilla = build_representation("vanilla-pretrained")
    k, k_turned = kradar.embed(scans), kradar.embed(turned)
    v, v_turned = vanilla.embed(scans), vanilla.embed(turned)
    assert np.abs(k - k_turned).max() < 1e-4
    next_scan = np.linalg.norm(v[1:] - v[:-1], axis=1).mean()
    assert np.linalg.norm(v - v_turned, axis=1).min() > next_scan
    assert np.allclose(np.linalg.norm(k, axis=1), 1, atol=1e-5)
