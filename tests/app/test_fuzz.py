"""Fuzzing the readers: mutated scans, pose files, .npy files, map.json and experiment files.

A seeded mutator derives every case from ``(target, case number)``, so a failure names the
case that reproduces it. Each mutated input must be read correctly (the result keeps the
reader's documented invariants) or refused with the project's own error type
(:class:`lookaround.core.errors.LookaroundError`); any other exception is a failure. The default
run tries :data:`CASES` inputs per target (over 1,000 in all); the ``slow`` variant ten
times as many (``pytest -m slow tests/app/test_fuzz.py``).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from online_helpers import store_synthetic

from lookaround.core.errors import LookaroundError
from lookaround.core.io import load_descriptors, load_positions
from lookaround.data import open_sequence, write_kitti_poses, write_oxford
from lookaround.data.png import PNG_SIGNATURE, read_gray_png, write_gray_png
from lookaround.experiment import load_experiment
from lookaround.online import load_map

SEED = 16
CASES = 300  # per target in the default run (9 targets)

# values a mutated text field takes: empty, huge, negative, non-finite, wrong type,
# non-UTF-8, and their kin
SPECIALS = ["nan", "inf", "-inf", "NaN", "1e999", "-1", "0", "-0", "1e-320", "", "x", "0x10",
            "99999999999999999999999", "-9223372036854775809", "1.5", "true", "[]", '"a"',
            "\x00", "é"]  # fmt: skip
JSON_SPECIALS: list[Any] = [None, -1, 0, 1, 2.5, -1e308, 1e308, float("nan"), float("inf"),
                            2**70, "x", "", [], {}, [1, 2], {"a": 1}, True, False,
                            "../../etc/passwd"]  # fmt: skip
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?")


class Mutator:
    """Seeded mutations of bytes, text and JSON documents."""

    def __init__(self, *key: int) -> None:
        self.rng = np.random.default_rng([SEED, *key])

    def pick(self, options: list[Any]) -> Any:
        return options[int(self.rng.integers(len(options)))]

    def bytes(self, data: bytes, start: int = 0, stop: int | None = None) -> bytes:
        """1-4 byte-level edits (bit flip, random byte, delete, insert, duplicate, truncate)
        at positions in ``[start, stop)``."""
        out = bytearray(data)
        for _ in range(int(self.rng.integers(1, 5))):
            hi = min(len(out), stop or len(out))
            if hi <= start:
                break
            i = int(self.rng.integers(start, hi))
            op = int(self.rng.integers(6))
            if op == 0:
                out[i] ^= 1 << int(self.rng.integers(8))
            elif op == 1:
                out[i] = int(self.rng.integers(256))
            elif op == 2:
                del out[i : i + int(self.rng.integers(1, 16))]
            elif op == 3:
                out[i:i] = self.rng.integers(0, 256, int(self.rng.integers(1, 16))).astype(
                    np.uint8).tobytes()  # fmt: skip
            elif op == 4:
                out[i:i] = out[i : i + int(self.rng.integers(1, 32))]
            else:
                del out[i:]
        return bytes(out)

    def text(self, text: str) -> bytes:
        """A line-, token- or byte-level edit of ``text`` (returned encoded)."""
        lines = text.splitlines()
        op = int(self.rng.integers(6))
        if op == 0 and lines:  # a number becomes a special value
            k = int(self.rng.integers(len(lines)))
            found = list(NUMBER.finditer(lines[k]))
            if found:
                m = self.pick(found)
                lines[k] = lines[k][: m.start()] + self.pick(SPECIALS) + lines[k][m.end() :]
        elif op == 1 and lines:  # a line deleted, duplicated, emptied or swapped
            k, j = (int(v) for v in self.rng.integers(len(lines), size=2))
            how = int(self.rng.integers(4))
            if how == 0:
                del lines[k]
            elif how == 1:
                lines.insert(k, lines[k])
            elif how == 2:
                lines[k] = self.pick(["", "#", " ", ",", lines[k][: len(lines[k]) // 2]])
            else:
                lines[k], lines[j] = lines[j], lines[k]
        elif op == 2 and lines:  # a field dropped or added
            k = int(self.rng.integers(len(lines)))
            sep = "," if "," in lines[k] else " "
            fields = lines[k].split(sep)
            if self.rng.random() < 0.5 and len(fields) > 1:
                del fields[int(self.rng.integers(len(fields)))]
            else:
                fields.insert(int(self.rng.integers(len(fields) + 1)), self.pick(SPECIALS))
            lines[k] = sep.join(fields)
        elif op == 3 and lines:  # several numbers of one line become specials
            k = int(self.rng.integers(len(lines)))
            lines[k] = NUMBER.sub(lambda m: self.pick(SPECIALS) if self.rng.random() < 0.3
                                  else m.group(), lines[k])  # fmt: skip
        else:
            return self.bytes(text.encode())
        return ("\n".join(lines) + "\n").encode()

    def json(self, document: Any) -> Any:
        """1-3 structural edits of a JSON document: a value replaced, a key deleted or
        renamed, somewhere in the tree."""
        doc = json.loads(json.dumps(document))
        for _ in range(int(self.rng.integers(1, 4))):
            parent, key = self._random_slot(doc)
            if parent is None:
                return self.pick(JSON_SPECIALS)
            op = int(self.rng.integers(3))
            if op == 0 or isinstance(parent, list):
                parent[key] = self.pick(JSON_SPECIALS)
            elif op == 1:
                del parent[key]
            else:
                parent[key + "_"] = parent.pop(key)
        return doc

    def _random_slot(self, doc: Any) -> tuple[Any, Any]:
        parent, key, node = None, None, doc
        while isinstance(node, (dict, list)) and len(node) and self.rng.random() < 0.75:
            keys = list(node) if isinstance(node, dict) else list(range(len(node)))
            parent, key = node, self.pick(keys)
            node = node[key]
        return parent, key


@dataclass
class Tally:
    """Inputs read correctly, refused with our error, and the failures (anything else)."""

    accepted: int = 0
    refused: int = 0
    failures: list[str] = field(default_factory=list)

    def run(self, name: str, n: int, case: Callable[[int], Any]) -> Tally:
        """Run ``case(k)`` for k < n, counting reads, refusals and failures."""
        failures = self.failures
        for k in range(n):
            try:
                case(k)
            except LookaroundError:
                self.refused += 1
            except Exception as error:  # noqa: BLE001 - any other exception is the finding
                failures.append(f"{name} case {k}: {type(error).__name__}: {error}"[:300])
            else:
                self.accepted += 1
        return self


# --- the targets: a valid input, a mutation of it, the reader and its invariants --------


def _scan_folder(root: Path) -> tuple[Path, np.ndarray]:
    rng = np.random.default_rng(SEED)
    ts = 1_547_131_046_000_000 + np.arange(3, dtype=np.int64) * 250_000
    write_oxford(root, ts, rng.integers(0, 256, (3, 40, 90), dtype=np.uint8))
    return root / "radar" / f"{ts[1]}.png", ts


def _check_scan(seq) -> None:
    scan = seq.read(1)
    assert scan.power.shape == (40, 90) and scan.power.dtype == np.float32
    assert np.isfinite(scan.power).all() and 0 <= scan.power.min() <= scan.power.max() <= 1
    assert scan.valid.sum() >= 36  # the default min_valid: 90 % of 40
    assert ((scan.azimuths >= 0) & (scan.azimuths < 2 * np.pi)).all()
    # one sweep: row times rise from its first row round the turn, circularly at most
    # one step back (to rows before the first present one, filled in after the last)
    ts = scan.row_timestamps
    assert (np.roll(ts, -1) < ts).sum() <= 1


def _png_chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    chunks, at = [], 8
    while at + 8 <= len(data):
        size = int.from_bytes(data[at : at + 4], "big")
        chunks.append((data[at + 4 : at + 8], data[at + 8 : at + 8 + size]))
        at += 12 + size
    return chunks


def _png_from_chunks(chunks: list[tuple[bytes, bytes]]) -> bytes:
    out = [PNG_SIGNATURE]
    for kind, body in chunks:
        crc = zlib.crc32(kind + body).to_bytes(4, "big")
        out.append(len(body).to_bytes(4, "big") + kind + body + crc)
    return b"".join(out)


def png_bytes(root: Path, n: int) -> Tally:
    """Byte edits of a scan file: the PNG container (signature, chunks, CRCs), or, half the
    time, of one chunk's contents with its CRC made right again, so that the edit reaches
    the header (IHDR: size, bit depth, colour type) or the zlib stream (IDAT)."""
    path, _ = _scan_folder(root)
    original = path.read_bytes()
    chunks = _png_chunks(original)

    def case(k: int) -> None:
        m = Mutator(1, k)
        if m.rng.random() < 0.5:
            path.write_bytes(m.bytes(original))
        else:
            i = int(m.rng.integers(len(chunks)))
            edited = list(chunks)
            edited[i] = (chunks[i][0], m.bytes(chunks[i][1]) if chunks[i][1] else b"\0")
            path.write_bytes(_png_from_chunks(edited))
        _check_scan(open_sequence(root))

    return Tally().run("png bytes", n, case)


def png_rows(root: Path, n: int) -> Tally:
    """Valid PNGs whose rows are edited: row headers (timestamps, encoder counts, valid
    flags), rows deleted, duplicated, reordered, zeroed, and the image cropped."""
    path, ts = _scan_folder(root)
    image = read_gray_png(path)

    def case(k: int) -> None:
        m = Mutator(2, k)
        rows = image.copy()
        op = int(m.rng.integers(5))
        if op == 0:  # header bytes of some rows
            header = rows[:, :11].copy().reshape(-1)
            edited = np.frombuffer(m.bytes(header.tobytes()), np.uint8)
            edited = np.resize(edited, header.size) if edited.size else np.zeros_like(header)
            rows[:, :11] = edited.reshape(-1, 11)
        elif op == 1:  # rows deleted
            keep = m.rng.random(len(rows)) > m.pick([0.02, 0.1, 0.5, 0.97])
            rows = rows[keep] if keep.any() else rows[:1]
        elif op == 2:  # rows duplicated or reordered
            order = np.arange(len(rows))
            i, j = (int(v) for v in m.rng.integers(len(rows), size=2))
            order[i] = j if m.rng.random() < 0.5 else order[i]
            if m.rng.random() < 0.5:
                order[[i, j]] = order[[j, i]]
            rows = rows[order]
        elif op == 3:  # a block of header columns zeroed or set
            a = int(m.rng.integers(11))
            rows[:, a : a + int(m.rng.integers(1, 11))] = m.pick([0, 255])
        else:  # columns cropped
            rows = rows[:, : int(m.rng.integers(1, rows.shape[1]))]
        write_gray_png(np.ascontiguousarray(rows), path)
        _check_scan(open_sequence(root))

    return Tally().run("png rows", n, case)


def oxford_csv(root: Path, n: int) -> Tally:
    """Line, field and byte edits of ``gt/radar_odometry.csv`` and ``radar.timestamps``."""
    ts = 1_547_131_046_000_000 + np.arange(12, dtype=np.int64) * 250_000
    poses = np.column_stack([np.arange(12.0), np.sin(np.arange(12.0)), np.zeros(12)])
    write_oxford(root, ts, np.zeros((12, 8, 10), np.uint8), poses=poses)
    shutil.rmtree(root / "radar")  # poses only
    files = {name: (root / name).read_text() for name in ("gt/radar_odometry.csv",
                                                          "radar.timestamps")}  # fmt: skip

    def case(k: int) -> None:
        m = Mutator(3, k)
        for name, text in files.items():
            (root / name).write_text(text)
        name = m.pick(list(files))
        (root / name).write_bytes(m.text(files[name]))
        seq = open_sequence(root, strict_poses=bool(m.rng.random() < 0.5))
        assert not np.isinf(seq.poses).any()
        assert (np.diff(seq.timestamps) > 0).all()

    return Tally().run("oxford csv", n, case)


def kitti_lines(root: Path, n: int) -> Tally:
    """Line, field and byte edits of a KITTI pose file."""
    path = root / "poses.txt"
    s = np.linspace(0, 3, 20)
    write_kitti_poses(path, np.column_stack([10 * np.cos(s), 5 * np.sin(s), s]))
    original = path.read_text()

    def case(k: int) -> None:
        path.write_bytes(Mutator(4, k).text(original))
        seq = open_sequence(path)
        assert seq.poses.shape == (len(seq), 3) and np.isfinite(seq.poses).all()

    return Tally().run("kitti lines", n, case)


def npy_headers(root: Path, n: int) -> Tally:
    """Byte edits of a ``.npy`` file, mostly in its header (magic, version, dict)."""
    path = root / "x.npy"
    np.save(path, np.random.default_rng(SEED).normal(size=(20, 3)))
    original = path.read_bytes()

    def case(k: int) -> None:
        m = Mutator(5, k)
        path.write_bytes(m.bytes(original, 0, 128 if m.rng.random() < 0.8 else None))
        reader = m.pick([load_descriptors, load_positions])
        arr = reader(path)
        assert arr.ndim == 2 and len(arr) > 0 and np.isfinite(arr).all()

    return Tally().run("npy headers", n, case)


def map_json(root: Path, n: int) -> Tally:
    """Structural and byte edits of a stored map's ``map.json``."""
    rng = np.random.default_rng(SEED)
    folder = store_synthetic(root / "map", rng.normal(size=(30, 8)), rng.normal(size=(30, 2)),
                             pca_dim=4)  # fmt: skip
    original = (folder / "map.json").read_text()
    document = json.loads(original)

    def case(k: int) -> None:
        m = Mutator(6, k)
        if m.rng.random() < 0.8:
            text = json.dumps(m.json(document)).encode()
        else:
            text = m.bytes(original.encode())
        (folder / "map.json").write_bytes(text)
        stored = load_map(folder)
        n_map, dim = stored.descriptors.shape
        assert stored.poses.shape == (n_map, 3) and stored.timestamps.shape == (n_map,)
        assert stored.project(np.zeros(stored.metadata["input_dim"])).shape == (dim,)

    return Tally().run("map.json", n, case)


EXPERIMENT = """
seed = 0
tuning_pairs = 1
radius = 15.0

[dataset]
kind = "simulated"
seed = 3
days = 4
rainy_probability = 0.3
[dataset.city]
blocks_x = 2
blocks_y = 2
[dataset.route]
n_edges = 3
retrace_edges = 1
[dataset.radar]
n_azimuths = 100
n_bins = 128
range_resolution = 1.2

[split]
train = 0.2
test = 0.8
min_spacing = 2.0

[traversals]
training = [1]
map = 0

[[representations]]
name = "raw-polar"
[[representations]]
name = "kradar"
seed = 2

[grid]
R = [4, 8]
W = [6, 10]

[search]
vmin = 0.8
vmax = 1.2
"""


def toml_files(root: Path, n: int) -> Tally:
    """Line, value and byte edits of an experiment file."""
    path = root / "experiment.toml"

    def case(k: int) -> None:
        path.write_bytes(Mutator(7, k).text(EXPERIMENT))
        config = load_experiment(path)
        json.dumps(config.to_dict())  # a loaded config is JSON-ready
        assert config.seed >= 0 and all(w >= 1 for w in config.grid.W)
        assert all(math.isfinite(x) for x in (config.radius, config.search.vmin,
                                                config.search.vmax))  # fmt: skip

    return Tally().run("toml", n, case)


# values of the wrong kind, or at the edges, for the Python API's arguments
ARGUMENTS: list[Any] = [None, True, False, 0, 1, -1, 3, 1.5, -0.0, float("nan"), float("inf"),
                        10**6, "", "3", "a", "mean", "max", "forward", "velodyne", b"x", [],
                        [1, 2], {}, {"a": 1}, (4, 4), np.int64(2), np.float32(0.5),
                        np.array(["a", "b"]), np.zeros(3), object(), Path("nowhere")]  # fmt: skip


def api_arguments(root: Path, n: int) -> Tally:
    """One argument of a public function set to a value of the wrong kind (or an edge):
    ``open_sequence``, ``Sequence.scan``, ``SearchConfig``, ``match_descriptors``,
    ``build_representation``, ``Localiser`` and its ``update``."""
    from lookaround.match import SearchConfig, match_descriptors
    from lookaround.online import Localiser
    from lookaround.represent.registry import build_representation

    folder, _ = _scan_folder(root / "seq")
    rng = np.random.default_rng(SEED)
    map_desc, query_desc = rng.random((40, 8)), rng.random((30, 8))
    open_keys = ["path", "format", "poses", "strict_poses", "max_range", "downsample",
                 "pooling", "min_valid"]  # fmt: skip
    search_keys = ["W", "R", "vmin", "vmax", "rwindow", "direction", "method", "n_velocities",
                   "causal", "colour"]  # fmt: skip
    options = {"raw-polar": ["thumbnail", "patch_size", "patch_normalise", "colour"],
               "ring-key": ["rings", "range_resolution"], "vlad": ["clusters"],
               "kradar": ["width", "input_size", "thumbnail"]}  # fmt: skip

    def call(m: Mutator) -> None:
        value = m.pick(ARGUMENTS)
        which = int(m.rng.integers(6))
        if which == 0:
            key = m.pick(open_keys)
            given = {"path": folder, key: value}
            seq = open_sequence(given.pop("path"), **given)
            _check_scan(seq)
        elif which == 1:
            scan = open_sequence(folder).scan(value)
            assert scan.shape == (40, 90)
        elif which == 2:
            settings = SearchConfig(**{m.pick(search_keys): value})
            assert settings.W % 2 == 0 and 0 <= settings.vmin <= settings.vmax
            assert isinstance(settings.causal, bool)
            matches = match_descriptors(map_desc, query_desc, settings)
            assert np.isfinite(matches.score[matches.defined]).all()
        elif which == 3:
            name = m.pick(list(options))
            rep = build_representation(name, **{m.pick(options[name]): value})
            assert rep.dim >= 1
        elif which == 4:
            Localiser(value if m.rng.random() < 0.5 else map_desc, W=value)
        else:
            result = Localiser(map_desc, W=4, R=4).update(value)
            assert result.index == -1 or 0 <= result.index < 40

    return Tally().run("api arguments", n, lambda k: call(Mutator(8, k)))


def special_files(root: Path, n: int) -> Tally:
    """Special files where a file is read or written: a FIFO, a character device, a loop
    of links, a dangling link, a folder, besides a regular file (which every reader
    reads, so both outcomes are reached)."""
    from lookaround.core.io import save_json
    from lookaround.data.outputs import check_output_file
    from lookaround.match import Matches, load_matches, save_matches

    special = root / "special"
    special.mkdir()
    os.mkfifo(special / "fifo")
    (special / "loop").symlink_to(special / "loop")
    (special / "dangling").symlink_to(special / "nowhere")
    (special / "folder").mkdir()
    paths = [special / name for name in ("fifo", "loop", "dangling", "folder")]
    paths.append(Path("/dev/null"))
    matches = Matches(np.array([1, -1]), np.array([0.5, np.nan]), np.zeros(2, np.int8))
    regular = save_matches(matches, root / "regular.csv", n_map=3)
    np.save(root / "regular.npy", np.ones((2, 2)))
    readers: list[Callable[[Path], Any]] = [
        load_descriptors, load_positions, load_matches, open_sequence, load_map,
        load_experiment,
    ]  # fmt: skip
    writers: list[Callable[[Path], Any]] = [
        lambda path: save_json({"a": 1}, path),
        lambda path: save_matches(matches, path),
        lambda path: np.save(path, np.ones(2)) if check_output_file(path) else None,
        lambda path: write_gray_png(np.zeros((2, 2), np.uint8), path),
    ]

    def case(k: int) -> None:
        m = Mutator(9, k)
        path = m.pick([*paths, regular, root / "regular.npy"])
        if m.rng.random() < 0.5:
            m.pick(readers if path.suffix != ".npy" else readers[:2])(path)
        elif path in paths:
            before = os.lstat(path)
            try:
                m.pick(writers)(path)
            finally:
                after = os.lstat(path)
                assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode)
        else:
            load_matches(regular)

    return Tally().run("special files", n, case)


TARGETS = [png_bytes, png_rows, oxford_csv, kitti_lines, npy_headers, map_json, toml_files,
           api_arguments, special_files]  # fmt: skip


@pytest.mark.parametrize("target", TARGETS, ids=lambda t: t.__name__)
def test_mutated_inputs_are_read_or_refused_with_our_error(tmp_path, target):
    tally = target(tmp_path, CASES)
    assert not tally.failures, "\n".join(tally.failures[:20])
    # not vacuous: the mutations reach both outcomes
    assert tally.accepted > 0 and tally.refused > 0, tally


@pytest.mark.slow
@pytest.mark.parametrize("target", TARGETS, ids=lambda t: t.__name__)
def test_ten_times_as_many_mutated_inputs(tmp_path, target):
    tally = target(tmp_path, 10 * CASES)
    assert not tally.failures, "\n".join(tally.failures[:20])
