import gzip
import os
import stat
import subprocess
import sys

import numpy as np
import pytest

from lookaround.core.errors import InputError
from lookaround.core.io import atomic_path, load_descriptors, load_positions
from lookaround.match import Matches, load_matches, save_matches


def test_matches_round_trip(tmp_path):
    m = Matches(
        index=np.array([-1, 3, 0]),
        score=np.array([np.nan, 0.25, 1 / 3]),
        direction=np.array([0, -1, 1], dtype=np.int8),
    )
    back = load_matches(save_matches(m, tmp_path / "sub" / "m.csv"))
    np.testing.assert_array_equal(back.index, m.index)
    np.testing.assert_array_equal(back.direction, m.direction)
    np.testing.assert_array_equal(back.score, m.score)  # bit-exact, NaN included


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


@pytest.mark.parametrize(
    "content, message",
    [
        ("q,i,s,d\n0,1,0.5,1\n", "expected header"),
        ("query,map_index,score,direction\n0,1,0.5\n", "malformed|4 columns"),
        ("query,map_index,score,direction\n1,1,0.5,1\n", "count 0, 1, 2"),
        ("query,map_index,score,direction\n0,-2,0.5,1\n", "map_index must be an integer"),
        ("query,map_index,score,direction\n0,1,0.5,2\n", "direction must be"),
        ("query,map_index,score,direction\n0,x,0.5,1\n", "malformed"),
    ],
)
def test_bad_matches_files(tmp_path, content, message):
    path = tmp_path / "m.csv"
    path.write_text(content)
    with pytest.raises(InputError, match=message):
        load_matches(path)


def test_descriptors(tmp_path):
    x = np.random.default_rng(0).random((4, 3)).astype(np.float32)
    np.save(tmp_path / "d.npy", x)
    np.testing.assert_array_equal(load_descriptors(tmp_path / "d.npy"), x)
    with pytest.raises(InputError, match="descriptor file not found"):
        load_descriptors(tmp_path / "missing.npy")
    (tmp_path / "bad.npy").write_bytes(b"not numpy")
    with pytest.raises(InputError, match="bad.npy is not a readable .npy array"):
        load_descriptors(tmp_path / "bad.npy")
    np.save(tmp_path / "nan.npy", np.array([[1.0, np.nan]]))
    with pytest.raises(InputError, match="nan.npy contains NaN"):
        load_descriptors(tmp_path / "nan.npy")
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object))
    with pytest.raises(InputError, match="obj.npy is not a readable"):
        load_descriptors(tmp_path / "obj.npy")


def test_positions_formats(tmp_path):
    xy = np.array([[1.0, 2.0], [3.0, 4.5]])
    np.save(tmp_path / "p.npy", np.c_[xy, [0.1, 0.2]])
    np.testing.assert_array_equal(load_positions(tmp_path / "p.npy"), xy)
    (tmp_path / "p.csv").write_text("# x, y\n1,2\n3,4.5\n")
    np.testing.assert_array_equal(load_positions(tmp_path / "p.csv"), xy)
    kitti = "\n".join(f"1 0 0 {x} 0 1 0 {y} 0 0 1 0" for x, y in xy) + "\n"
    with gzip.open(tmp_path / "p.txt.gz", "wt") as f:
        f.write(kitti)
    np.testing.assert_array_equal(load_positions(tmp_path / "p.txt.gz"), xy)


@pytest.mark.parametrize(
    "content, message",
    [
        ("", "holds no poses"),
        ("1 2 3 4\n", "expected 2"),
        ("1 nan\n", r"p\.txt, line 1: position \[1\.0, nan\] is not finite"),
        ("# x y\n\n1 2\n3 inf\n", r"p\.txt, line 4: position \[3\.0, inf\] is not finite"),
        ("1 x\n", "not a readable pose file"),
    ],
)
def test_bad_positions_files(tmp_path, content, message):
    path = tmp_path / "p.txt"
    path.write_text(content)
    with pytest.raises(InputError, match=message):
        load_positions(path)


def test_a_non_finite_npy_position_names_its_row(tmp_path):
    np.save(tmp_path / "p.npy", np.array([[0.0, 1.0, 0.0], [2.0, -np.inf, 0.0]]))
    with pytest.raises(InputError, match=r"p\.npy, row 1: position \[2\.0, -inf\] is not"):
        load_positions(tmp_path / "p.npy")


def test_atomic_outputs_get_ordinary_permissions(tmp_path):
    import os

    mask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "out.txt") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(mask)
    assert (tmp_path / "out.txt").stat().st_mode & 0o777 == 0o644


def _special_files(tmp_path):
    """A folder, a FIFO, a symbolic link to another file, a loop of links and (when this
    user may make one) a character device, each where an output would go."""
    (tmp_path / "folder").mkdir()
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "target.txt").write_text("target")
    (tmp_path / "link").symlink_to(tmp_path / "target.txt")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    names = {
        "folder": "a folder",
        "fifo": "a FIFO",
        "link": "a symbolic link",
        "loop": "a symbolic link",
    }
    try:
        os.mknod(tmp_path / "null", stat.S_IFCHR | 0o666, os.makedev(1, 3))
        names["null"] = "a character device"
    except PermissionError:
        pass
    return names


def test_an_output_over_a_special_file_is_refused_naming_it(tmp_path):
    for name, kind in _special_files(tmp_path).items():
        before = os.lstat(tmp_path / name)
        with pytest.raises(InputError, match=rf"{name} exists and is {kind}.*not a regular"):
            with atomic_path(tmp_path / name) as tmp:
                tmp.write_text("output")
        after = os.lstat(tmp_path / name)
        assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode)
    assert (tmp_path / "target.txt").read_text() == "target"
    assert not list(tmp_path.glob(".*"))  # no temporary left


FULL_DISK = """
import resource, sys
from lookaround.core.io import save_json
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
try:
    save_json(list(range(10000)), sys.argv[1])
except Exception as error:
    print(type(error).__name__, error)
"""


def test_a_write_past_a_file_size_limit_names_the_file(tmp_path):
    out = tmp_path / "big.json"
    done = subprocess.run(
        [sys.executable, "-c", FULL_DISK, str(out)], capture_output=True, text=True, check=True
    )
    assert done.stdout.startswith(f"WriteError cannot write {out}: File too large")
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary


def test_a_matches_file_records_its_maps_size_and_evaluate_checks_it(tmp_path, capsys):
    from lookaround.app.cli import run
    from lookaround.evaluate import evaluate_matches

    m = Matches(index=np.array([-1, 3, 0]), score=np.array([np.nan, 0.5, 0.25]),
                direction=np.array([0, 1, 1], dtype=np.int8))  # fmt: skip
    path = save_matches(m, tmp_path / "m.csv", n_map=5)
    assert path.read_text().splitlines()[:2] == ["# n_map = 5", "query,map_index,score,direction"]
    back = load_matches(path)
    assert back.n_map == 5 and load_matches(save_matches(back, tmp_path / "again.csv")).n_map == 5
    xy = np.zeros((3, 2))
    with pytest.raises(InputError, match="a map of 5 rows but map_xy has 4 positions"):
        evaluate_matches(back, np.zeros((4, 2)), xy)
    evaluate_matches(back, np.zeros((5, 2)), xy)
    np.savetxt(tmp_path / "map.txt", np.zeros((6, 2)))
    np.savetxt(tmp_path / "query.txt", xy)
    poses = [
        "--map-poses",
        str(tmp_path / "map.txt"),
        "--query-poses",
        str(tmp_path / "query.txt"),
    ]
    assert run(["evaluate", str(path), *poses]) == 1
    assert "map of 5 rows but map_xy has 6" in capsys.readouterr().err
    with pytest.raises(InputError, match="map row 3 of a map of 3 rows"):
        save_matches(m, tmp_path / "small.csv", n_map=3)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"query,map_index,score,direction\n0,3,nan,1\n", "query 0 is matched to map row 3 with"),
        (b"query,map_index,score,direction\n0,3,inf,1\n", "a match needs a finite score"),
        (b"# n_map = 2\nquery,map_index,score,direction\n0,3,0.5,1\n", "records a map of 2"),
        (b"# n_map = x\nquery,map_index,score,direction\n", "line 1 must be '# n_map = N'"),
        (b"\x89PNG\r\n\x1a\n\xff\xfe\x00binary", "is not a text matches CSV"),
    ],
)
def test_matches_without_scores_or_of_another_map_or_not_text_are_refused(
    tmp_path, content, message
):
    (tmp_path / "m.csv").write_bytes(content)
    with pytest.raises(InputError, match=message):
        load_matches(tmp_path / "m.csv")


def test_an_input_that_is_not_a_regular_file_is_named_as_what_it_is(tmp_path):
    names = _special_files(tmp_path)
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    expected = {**names, "link": None, "loop": "cannot be read: Too many levels of symbolic links",
                "dangling": "not found"}  # fmt: skip
    for name, message in expected.items():
        if message is None:  # a link to a regular file is read through
            continue
        for read in (load_descriptors, load_positions, load_matches):
            with pytest.raises(InputError, match=message):
                read(tmp_path / name)


def test_descriptors_whose_distances_overflow_are_refused_naming_the_file(tmp_path):
    np.save(tmp_path / "huge.npy", np.full((3, 4), 1e300))
    with pytest.raises(InputError, match=r"huge.npy: descriptor values up to 1e\+300 are too"):
        load_descriptors(tmp_path / "huge.npy")
    np.save(tmp_path / "large.npy", np.full((3, 4), 1e100))
    assert load_descriptors(tmp_path / "large.npy").shape == (3, 4)
