import dataclasses
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lookaround.app.cli import run
from lookaround.core.errors import InputError
from lookaround.core.io import SAMPLE_BYTES, file_fingerprint
from lookaround.data import open_sequence
from lookaround.data.png import read_gray_png
from lookaround.represent import RawCartesian, RawPolar
from lookaround.represent.embed import embed_rows, embed_sequence
from lookaround.represent.registry import build_representation
from lookaround.sim import CityConfig, RadarConfig, RouteConfig, SimulationConfig, simulate
from lookaround.sim.traversal import write_simulated


@pytest.fixture(scope="module")
def day():
    config = SimulationConfig(
        seed=4,
        n_days=1,
        city=CityConfig(blocks_x=2, blocks_y=2),
        route=RouteConfig(n_edges=2, retrace_edges=0),
    )
    return simulate(config)[0]


class Counting:
    """A representation that counts the scans it embeds."""

    name, dim, key = "counting", 3, "counting-v1"

    def __init__(self):
        self.seen = 0

    def embed(self, scans):
        self.seen += len(scans)
        return np.stack(
            [scans.mean(axis=(1, 2)), scans.max(axis=(1, 2)), scans[:, 0].mean(axis=1)], axis=1
        ).astype(np.float32)


def test_cache_is_written_then_reused(day, tmp_path):
    rep = Counting()
    first = embed_sequence(day, rep, tmp_path, batch_size=7)
    assert not first.reused and first.descriptors.shape == (len(day), 3)
    assert rep.seen == len(day)
    np.testing.assert_allclose(first.descriptors[5], rep.embed(day.scan(5)[None])[0])
    again = embed_sequence(day, rep, tmp_path)
    assert again.reused and again.path == first.path
    assert rep.seen == len(day) + 1  # only the check above, nothing re-embedded
    np.testing.assert_array_equal(again.descriptors, first.descriptors)


def test_changed_representation_or_scans_recompute(day, tmp_path):
    a = embed_sequence(day, RawPolar((16, 16)), tmp_path)
    b = embed_sequence(day, RawPolar((8, 8)), tmp_path)
    assert a.path != b.path and b.descriptors.shape[1] == 64
    net_a = embed_sequence(day, build_representation("kradar", seed=0, width=0.0625,
                                                    input_size=(64, 32), descriptor_size=256),
                           tmp_path)  # fmt: skip
    net_b = embed_sequence(day, build_representation("kradar", seed=1, width=0.0625,
                                                    input_size=(64, 32), descriptor_size=256),
                           tmp_path)  # fmt: skip
    assert net_a.path != net_b.path  # different weights, different key
    assert not np.allclose(net_a.descriptors, net_b.descriptors)


def test_interrupted_embedding_leaves_no_cache(day, tmp_path):
    class Failing(Counting):
        def embed(self, scans):
            if self.seen > 10:
                raise RuntimeError("interrupted")
            return super().embed(scans)

    with pytest.raises(RuntimeError):
        embed_sequence(day, Failing(), tmp_path, batch_size=8)
    assert list(tmp_path.iterdir()) == []
    assert not embed_sequence(day, Counting(), tmp_path).reused


class Formed:
    """``sequence`` that counts the scans it forms."""

    def __init__(self, sequence):
        self.sequence, self.formed = sequence, 0

    def __len__(self):
        return len(self.sequence)

    def __getattr__(self, name):
        return getattr(self.sequence, name)

    def iter_scans(self, indices=None, workers=1):
        for scan in self.sequence.iter_scans(indices, workers):
            self.formed += 1
            yield scan


def test_rows_of_a_partial_cache_equal_those_of_the_whole_embedding(day, tmp_path):
    rows = [40, 3, 4, 5, 17, 3, len(day) - 1]  # any order, repeats ignored
    reps = [RawPolar((8, 8)), Counting()]
    part = embed_rows(day, reps, tmp_path / "part", rows)
    for found, whole in zip(part, embed_rows(day, reps, tmp_path / "whole"), strict=True):
        assert found.path.name == whole.path.name  # the same content key
        assert found.computed == 6 and not found.reused
        np.testing.assert_array_equal(found.descriptors[sorted(set(rows))],
                                      whole.descriptors[sorted(set(rows))])  # fmt: skip
        others = np.setdiff1d(np.arange(len(day)), rows)
        assert np.isnan(found.descriptors[others]).all()
    sidecar = json.loads(part[0].path.with_suffix(".json").read_text())
    assert sidecar["filled"] == [[3, 6], [17, 18], [40, 41], [len(day) - 1, len(day)]]
    whole_sidecar = json.loads((tmp_path / "whole" / part[0].path.with_suffix(".json").name)
                               .read_text())  # fmt: skip
    assert "filled" not in whole_sidecar  # a complete file's sidecar is as it always was
    for bad, message in (([len(day)], "scan indices in"), ([-1], "scan indices in"),
                         ([[1, 2]], "1-D list"), ([1.5], "1-D list")):  # fmt: skip
        with pytest.raises(InputError, match=message):
            embed_rows(day, reps, tmp_path, bad)


def test_each_scan_is_formed_once_and_only_missing_rows_are_computed(day, tmp_path):
    sequence, polar, counting = Formed(day), RawPolar((8, 8)), Counting()
    first = embed_rows(sequence, [polar, counting], tmp_path, range(10, 30))
    assert sequence.formed == 20 and counting.seen == 20  # once for both representations
    assert [e.computed for e in first] == [20, 20]
    again = embed_rows(sequence, [polar, counting], tmp_path, range(10, 30))
    assert sequence.formed == 20 and counting.seen == 20  # a rerun computes nothing
    assert all(e.reused and e.computed == 0 for e in again)
    more = embed_rows(sequence, [polar, counting], tmp_path, range(20, 40))
    assert sequence.formed == 30 and counting.seen == 30  # only rows 30..39
    assert [e.path for e in more] == [e.path for e in first]
    one = embed_rows(sequence, [polar, RawPolar((4, 4))], tmp_path, range(25, 45))
    assert sequence.formed == 50  # rows 40..44 for both, 25..39 for the new one: 20 scans
    assert [e.computed for e in one] == [5, 20]
    whole = embed_sequence(sequence, counting, tmp_path)  # completes the file
    assert whole.computed == len(day) - 30 and not np.isnan(whole.descriptors).any()
    assert "filled" not in json.loads(whole.path.with_suffix(".json").read_text())
    assert embed_sequence(sequence, counting, tmp_path).reused
    reference = embed_sequence(day, Counting(), tmp_path / "reference").descriptors
    np.testing.assert_array_equal(whole.descriptors, reference)


def test_an_interrupted_partial_embedding_keeps_the_previous_cache(day, tmp_path):
    class Failing(Counting):
        def embed(self, scans):
            if self.seen >= 8:
                raise RuntimeError("interrupted")
            return super().embed(scans)

    first = embed_rows(day, [Counting()], tmp_path, range(0, 8))[0]
    before = np.array(first.descriptors)
    with pytest.raises(RuntimeError):
        embed_rows(day, [Counting(), Failing()], tmp_path, range(0, 30), batch_size=8)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [first.path.name, first.path.with_suffix(".json").name]
    )  # no temporary, no file of the failed representation
    kept = embed_rows(day, [Counting()], tmp_path, range(0, 8))[0]
    assert kept.reused
    np.testing.assert_array_equal(kept.descriptors, before)
    (tmp_path / first.path.with_suffix(".json").name).write_text("{broken")
    assert embed_rows(day, [Counting()], tmp_path, range(0, 8))[0].computed == 8


def test_raw_cartesian_is_rotation_aware_and_normalised(day):
    rep = RawCartesian(day.range_resolution, thumbnail=32)
    scan = day.scan(3)
    d = rep.embed(np.stack([scan, np.roll(scan, 100, axis=0)]))
    assert d.shape == (2, 1024)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=1e-5)
    # a quarter turn of the scan turns the Cartesian thumbnail by 90 degrees
    a, b = d[0].reshape(32, 32), d[1].reshape(32, 32)
    best = min(np.abs(np.rot90(a, k) - b).mean() for k in range(4))
    assert best < 0.5 * np.abs(a - b).mean()
    with pytest.raises(InputError, match="range_resolution"):
        RawCartesian(0.0)


@pytest.fixture(scope="module")
def folder(day, tmp_path_factory):
    return write_simulated(day, tmp_path_factory.mktemp("written") / "seq")


def test_embed_command(folder, tmp_path, capsys):
    args = ["embed", str(folder), "--cache", str(tmp_path / "cache"), "--representation",
            "raw-polar", "--workers", "1"]  # fmt: skip
    assert run(args) == 0
    assert "wrote" in capsys.readouterr().err
    assert run(args) == 0
    assert "reused" in capsys.readouterr().err


def test_train_command_on_simulated_folders(day, folder, tmp_path, capsys):
    truth = folder / "gt" / "ground_truth_kitti.txt"
    out = tmp_path / "run"
    args = [
        "train",
        str(folder),
        "--poses",
        str(truth),
        "--out",
        str(out),
        "--width",
        "0.0625",
        "--input-size",
        "64",
        "32",
        "--descriptor-size",
        "256",
        "--epochs",
        "1",
        "--batches-per-epoch",
        "2",
        "--validate",
        str(folder),
        str(folder),
    ]
    assert run(args) == 0
    assert (out / "last.safetensors").is_file() and (out / "history.csv").is_file()
    rows = (out / "history.csv").read_text().splitlines()
    assert len(rows) == 3  # header, untrained, epoch 1
    assert "recall@1" in capsys.readouterr().err
    # the trained model embeds through the cache
    assert (
        run(
            [
                "embed",
                str(folder),
                "--cache",
                str(tmp_path / "c"),
                "--model",
                str(out / "last.safetensors"),
                "--workers",
                "1",
            ]
        )
        == 0
    )
    cached = sorted((tmp_path / "c").glob("*.npy"))
    assert len(cached) == 1 and np.load(cached[0]).shape == (len(day), 256)


def test_train_rejects_mismatched_poses(day, folder, tmp_path, capsys):
    np.savetxt(tmp_path / "short.txt", np.zeros((5, 2)))
    code = run(
        [
            "train",
            str(folder),
            "--poses",
            str(tmp_path / "short.txt"),
            "--out",
            str(tmp_path / "run"),
        ]
    )
    assert code == 1
    assert f"{len(day)} scans but 5 positions" in capsys.readouterr().err


def _replace_scan(path, image):
    """Write ``image`` over the PNG at ``path``, keeping its name and mtime."""
    from lookaround.data.png import write_gray_png

    stat = path.stat()
    write_gray_png(image, path)
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))


def test_a_replaced_scan_with_the_same_name_and_mtime_is_re_embedded(folder, tmp_path):
    seq_dir = shutil.copytree(folder, tmp_path / "seq", copy_function=shutil.copy2)
    cache = tmp_path / "cache"
    first = embed_sequence(open_sequence(seq_dir), RawPolar((16, 16)), cache)
    scans = sorted((seq_dir / "radar").glob("*.png"))
    image = read_gray_png(scans[3]).copy()
    image[:, 11:] = 255 - image[:, 11:]  # new power, same row headers
    _replace_scan(scans[3], image)
    second = embed_sequence(open_sequence(seq_dir), RawPolar((16, 16)), cache)
    assert not second.reused and second.path != first.path
    changed = np.flatnonzero(np.any(second.descriptors != first.descriptors, axis=1))
    assert changed.tolist() == [3]
    again = embed_sequence(open_sequence(seq_dir), RawPolar((16, 16)), cache)
    assert again.reused and again.path == second.path


def test_a_changed_city_changes_the_simulated_fingerprint(day):
    config = SimulationConfig(seed=4, n_days=1, city=CityConfig(blocks_x=2, blocks_y=2),
                              route=RouteConfig(n_edges=2, retrace_edges=0))  # fmt: skip
    assert simulate(config)[0].fingerprint == day.fingerprint  # deterministic
    taller = dataclasses.replace(config, city=CityConfig(blocks_x=2, blocks_y=2, block_size=90.0))
    assert simulate(taller)[0].fingerprint != day.fingerprint
    other_radar = dataclasses.replace(config, radar=RadarConfig(n_azimuths=200))
    assert simulate(other_radar)[0].fingerprint != day.fingerprint


def test_a_new_scan_model_changes_the_simulated_fingerprint(monkeypatch):
    # the same configuration formed by other scan-formation code is another content
    from lookaround.sim import radar

    config = SimulationConfig(seed=4, n_days=1, city=CityConfig(blocks_x=2, blocks_y=2),
                              route=RouteConfig(n_edges=2, retrace_edges=0))  # fmt: skip
    before = simulate(config)[0].fingerprint
    monkeypatch.setattr(radar, "SCAN_MODEL", radar.SCAN_MODEL + 1)
    assert simulate(config)[0].fingerprint != before


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_the_tail_of_a_png_changes_with_any_pixel(data):
    """The premise of the sampled fingerprint: a PNG's last bytes (the Adler-32 of its
    pixels, the CRC of its data chunk) change when any one pixel does."""
    from lookaround.data.png import write_gray_png

    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    image = rng.integers(0, 256, (40, 300), dtype=np.uint8)
    row, col = data.draw(st.integers(0, 39)), data.draw(st.integers(0, 299))
    changed = image.copy()
    changed[row, col] ^= data.draw(st.integers(1, 255))
    with tempfile.TemporaryDirectory() as tmp:
        a, b = Path(tmp) / "a.png", Path(tmp) / "b.png"
        write_gray_png(image, a)
        write_gray_png(changed, b)
        assert a.read_bytes()[-20:] != b.read_bytes()[-20:]
        os.utime(b, ns=(a.stat().st_atime_ns, a.stat().st_mtime_ns))
        assert file_fingerprint(a) != file_fingerprint(b)


def test_file_fingerprint_covers_size_mtime_and_sampled_blocks(tmp_path):
    path = tmp_path / "f.bin"
    data = bytearray(np.random.default_rng(0).integers(0, 256, 5 * SAMPLE_BYTES, np.uint8))
    path.write_bytes(data)
    stat = path.stat()
    key = file_fingerprint(path)

    def rewritten(content, mtime_ns=stat.st_mtime_ns):
        path.write_bytes(content)
        os.utime(path, ns=(stat.st_atime_ns, mtime_ns))
        return file_fingerprint(path)

    assert rewritten(bytes(data)) == key  # same bytes and time: same key
    assert rewritten(bytes(data), stat.st_mtime_ns + 1) != key
    for offset in (0, len(data) // 2, len(data) - 1):  # first, middle, last block
        flipped = bytearray(data)
        flipped[offset] ^= 1
        assert rewritten(bytes(flipped)) != key
    assert rewritten(bytes(data) + b"x") != key
    with pytest.raises(InputError, match="cannot read"):
        file_fingerprint(tmp_path / "missing.bin")


def test_temporaries_of_a_killed_embedding_are_removed_on_rerun(day, tmp_path):
    rep = Counting()
    path = embed_sequence(day, rep, tmp_path).path
    path.unlink()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = socket.gethostname()
    stale = tmp_path / f".{path.name}.{host}-{dead.pid}.k3j2.npy"
    live = tmp_path / f".{path.name}.{host}-{os.getpid()}.x9q1.npy"  # still writing
    other_host = tmp_path / f".{path.name}.elsewhere-{dead.pid}.a1b2.npy"
    for temporary in (stale, live, other_host):
        temporary.write_bytes(b"partial")
    assert not embed_sequence(day, rep, tmp_path).reused
    assert not stale.exists() and live.exists() and other_host.exists()


SLOW_EMBEDDING = """
import sys, time
import numpy as np
from lookaround.represent.embed import embed_rows, embed_sequence
from lookaround.sim import CityConfig, RouteConfig, SimulationConfig, simulate

class Slow:
    name, dim, key = "counting", 3, "counting-v1"
    def embed(self, scans):
        time.sleep(0.5)
        return np.zeros((len(scans), 3), np.float32)

day = simulate(SimulationConfig(seed=4, n_days=1, city=CityConfig(blocks_x=2, blocks_y=2),
                                route=RouteConfig(n_edges=2, retrace_edges=0)))[0]
embed_sequence(day, Slow(), sys.argv[1], batch_size=1)
"""


def test_a_sigkilled_embedding_leaves_nothing_after_the_rerun(day, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    child = subprocess.Popen([sys.executable, "-c", SLOW_EMBEDDING, str(tmp_path)], env=env)
    try:
        for _ in range(600):  # up to 60 s for the child to start writing
            if list(tmp_path.glob(".*")) or child.poll() is not None:
                break
            time.sleep(0.1)
        assert child.poll() is None, "the child finished before it could be killed"
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait()
    (left,) = tmp_path.iterdir()  # only the killed run's temporary
    assert left.name.startswith(".") and left.name.endswith(".npy")
    result = embed_sequence(day, Counting(), tmp_path)
    assert not result.reused
    assert list(tmp_path.glob(".*")) == [] and sorted(tmp_path.iterdir()) == sorted(
        [result.path, result.path.with_suffix(".json")]
    )


def test_a_sequence_without_a_fingerprint_is_refused(tmp_path):
    class Anonymous:
        name, range_resolution = "anonymous", 1.0
        timestamps = np.arange(3, dtype=np.int64)

        def __len__(self):
            return 3

    with pytest.raises(InputError, match="anonymous has no content fingerprint"):
        embed_sequence(Anonymous(), Counting(), tmp_path)
    assert list(tmp_path.iterdir()) == []


FULL_DISK_EMBEDDING = """
import sys
import numpy as np
from lookaround.represent.embed import embed_sequence

class Wide:  # 64 scans of 4 KiB descriptors: 1 MiB, more than the disk holds
    name, dim, key = "wide", 1024, "wide-v1"
    def embed(self, scans):
        return np.ones((len(scans), 1024), np.float32)

class Scans:
    name, range_resolution, fingerprint = "scans", 1.0, "f" * 32
    timestamps = np.arange(64, dtype=np.int64)
    poses = np.zeros((64, 3))
    def __len__(self):
        return 64
    def scan(self, i):
        return np.zeros((4, 4), np.float32)
    def iter_scans(self, indices=None, workers=1):
        return (self.scan(i) for i in (range(64) if indices is None else indices))

try:
    embed_sequence(Scans(), Wide(), sys.argv[1])
except Exception as error:
    print(type(error).__name__, error)
"""


@pytest.fixture
def small_disk(tmp_path):
    """A 256 KiB tmpfs at ``tmp_path / "disk"`` (skips where this user cannot mount one)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)],
                             capture_output=True, check=False)  # fmt: skip
    if mounted.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_embedding_onto_a_full_disk_is_an_error_naming_the_file(small_disk):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    for _ in range(2):  # the rerun too
        done = subprocess.run([sys.executable, "-c", FULL_DISK_EMBEDDING, str(small_disk)],
                              capture_output=True, text=True, env=env, check=False)  # fmt: skip
        assert done.returncode == 0, f"exit {done.returncode}: {done.stderr[-500:]}"
        assert done.stdout.startswith(f"WriteError cannot write {small_disk}/scans.wide-v1.")
        assert "No space left on device" in done.stdout
        assert list(small_disk.iterdir()) == []  # no partial file, no temporary
