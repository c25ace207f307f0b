import json

import numpy as np
import pytest
import torch
from represent_helpers import random_scans
from safetensors.torch import save_file

from lookaround.core.errors import InputError
from lookaround.represent import (
    NetConfig,
    load_model,
    load_weights,
    make_net,
    read_checkpoint,
    save_checkpoint,
)

CONFIG = NetConfig(width=0.125, input_size=(64, 48))


def embed(net, scans):
    with torch.no_grad():
        return net.eval()(torch.from_numpy(scans)).numpy()


def test_round_trip_weights_config_hash_and_optimizer(tmp_path):
    net = make_net(CONFIG, seed=1)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    net(torch.from_numpy(random_scans(2, 64, 48, seed=0))).sum().backward()
    opt.step()
    path = tmp_path / "sub" / "net.safetensors"
    digest = save_checkpoint(path, net, opt, train={"epoch": 3})
    ckpt = read_checkpoint(path)
    assert ckpt.config == CONFIG and ckpt.model_sha256 == digest and ckpt.train == {"epoch": 3}
    back = load_model(path)
    scans = random_scans(3, 64, 48, seed=1)
    np.testing.assert_array_equal(embed(back, scans), embed(net, scans))
    opt2 = torch.optim.Adam(make_net(CONFIG).parameters())
    opt2.load_state_dict(ckpt.optimizer_state)
    saved, restored = opt.state_dict()["state"], opt2.state_dict()["state"]
    assert saved.keys() == restored.keys()
    for index, entry in saved.items():
        torch.testing.assert_close(entry["exp_avg_sq"], restored[index]["exp_avg_sq"])
        torch.testing.assert_close(entry["step"], restored[index]["step"])
    assert not list(path.parent.glob(".*"))  # the atomic write left no temporary file


def test_hash_identifies_the_weights(tmp_path):
    a = save_checkpoint(tmp_path / "a.safetensors", make_net(CONFIG, seed=1))
    b = save_checkpoint(tmp_path / "b.safetensors", make_net(CONFIG, seed=1))
    c = save_checkpoint(tmp_path / "c.safetensors", make_net(CONFIG, seed=2))
    assert a == b != c and len(a) == 64


def test_wrong_shape_names_the_file_and_tensor(tmp_path):
    path = tmp_path / "wide.safetensors"
    save_checkpoint(path, make_net(NetConfig(width=0.25, input_size=(64, 48))))
    with pytest.raises(InputError, match=r"wide\.safetensors: tensor '.*' has shape"):
        load_weights(make_net(CONFIG), read_checkpoint(path))


def test_corrupt_files_are_clear_errors(tmp_path):
    good = tmp_path / "good.safetensors"
    save_checkpoint(good, make_net(CONFIG))
    raw = good.read_bytes()

    truncated = tmp_path / "truncated.safetensors"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(InputError, match=r"truncated\.safetensors is not a readable safetensors"):
        read_checkpoint(truncated)

    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"not a checkpoint at all" * 10)
    with pytest.raises(InputError, match=r"garbage\.safetensors is not a readable"):
        read_checkpoint(garbage)

    flipped = tmp_path / "flipped.safetensors"
    body = bytearray(raw)
    body[-5] ^= 0xFF  # a weight byte, after the header
    flipped.write_bytes(bytes(body))
    with pytest.raises(InputError, match=r"flipped\.safetensors: weights do not match their hash"):
        read_checkpoint(flipped)

    foreign = tmp_path / "foreign.safetensors"
    save_file({"w": torch.zeros(2)}, str(foreign), metadata={"config": json.dumps({})})
    with pytest.raises(InputError, match=r"foreign\.safetensors: not a lookaround network"):
        read_checkpoint(foreign)

    with pytest.raises(InputError, match="checkpoint file not found"):
        read_checkpoint(tmp_path / "missing.safetensors")
