"""The data commands of the CLI: info, show, align."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lookaround.app.cli import run
from lookaround.core.geometry import compose
from lookaround.data import DataError, write_kitti_poses, write_oxford
from lookaround.data.align import read_aligned_poses


def test_info_describes_a_sequence(tmp_path, capsys):
    ts = 1_000_000 + np.arange(5, dtype=np.int64) * 250_000
    poses = np.column_stack([np.arange(5) * 2.0, np.zeros(5), np.zeros(5)])
    write_oxford(tmp_path / "seq", ts, np.zeros((5, 16, 50), np.uint8), poses=poses)
    assert run(["info", str(tmp_path / "seq")]) == 0
    out = capsys.readouterr().out
    for expected in (
        "format: oxford",
        "scans: 5",
        "duration_s: 1.0",
        "distance_m: 8.0",
        "range_resolution_m: 0.0432",
        "pose_source: odometry",
        "range_bins: 50",
    ):
        assert expected in out


def test_info_on_a_missing_path_is_a_one_line_error(tmp_path, capsys):
    assert run(["info", str(tmp_path / "absent")]) == 1
    assert "sequence not found" in capsys.readouterr().err


def test_show_writes_polar_and_cartesian_pngs(tmp_path):
    ts = np.array([7, 8], dtype=np.int64)
    write_oxford(tmp_path / "seq", ts, np.full((2, 32, 40), 90, np.uint8))
    assert run(["show", str(tmp_path / "seq"), "--index", "1", "--out", str(tmp_path / "o")]) == 0
    written = sorted(p.name for p in (tmp_path / "o").glob("*.png"))
    assert written == ["seq_8_cartesian.png", "seq_8_polar.png"]
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [".lookaround", *written]
    assert all((tmp_path / "o" / n).read_bytes()[:4] == b"\x89PNG" for n in written)


def test_show_and_embed_refuse_a_scan_with_half_its_rows_unless_told(
    tmp_path, capsys, monkeypatch
):
    from lookaround.app.cli import console
    from lookaround.data.oxford import encode_scan
    from lookaround.data.png import write_gray_png

    monkeypatch.setattr(console, "width", 10_000)  # messages on one line
    ts = np.array([1_000_000, 1_250_000], dtype=np.int64)
    write_oxford(tmp_path / "seq", ts, np.full((2, 32, 40), 90, np.uint8))
    half = encode_scan(np.full((32, 40), 90, np.uint8), int(ts[1]), 250_000)[:16]
    write_gray_png(half, tmp_path / "seq" / "radar" / f"{ts[1]}.png")
    show = ["show", str(tmp_path / "seq"), "-i", "1", "--out", str(tmp_path / "o")]
    embed = ["embed", str(tmp_path / "seq"), "--cache", str(tmp_path / "c"),
             "--representation", "raw-polar", "--workers", "1"]  # fmt: skip
    for command in (show, embed):
        assert run(command) == 1
        err = capsys.readouterr().err
        assert f"{ts[1]}.png: only 16 of the 32 azimuths are valid" in err
        assert "Traceback" not in err
    assert run([*show, "--min-valid", "0.5"]) == 0
    assert run([*embed, "--min-valid", "0.5"]) == 0
    assert run([*show, "--min-valid", "2"]) == 2  # a usage error naming the option
    assert "--min-valid" in capsys.readouterr().err
    assert run([*show[:-2], "-i", "99", "--out", str(tmp_path / "o")]) == 1
    assert "scan index 99 out of range for 2 scans" in capsys.readouterr().err


def test_align_writes_poses_residuals_and_a_plot(tmp_path):
    s = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    loop = np.column_stack([200 * np.cos(s), 120 * np.sin(2 * s), s + np.pi / 2])
    loop = np.concatenate([np.repeat(loop[:1], 20, axis=0), loop])  # stopped at the start
    write_kitti_poses(tmp_path / "a_gt.txt", loop)
    write_kitti_poses(tmp_path / "b_gt.txt", compose(np.array([5.0, -3.0, 0.1]), loop))
    out = tmp_path / "aligned"
    assert (
        run(["align", str(tmp_path / "a_gt.txt"), str(tmp_path / "b_gt.txt"), "--out", str(out)])
        == 0
    )
    summary = json.loads((out / "alignment.json").read_text())
    (query,) = summary["queries"]
    assert query["name"] == "b" and query["residual_p90_m"] < 0.05 and query["common_point"]
    assert {p.name for p in out.iterdir()} == {
        ".lookaround",
        "a_aligned.txt",
        "b_aligned.txt",
        "alignment.json",
        "alignment.png",
    }


def test_traversals_of_one_name_get_their_own_aligned_poses(tmp_path, capsys):
    """A query folder named like the map's: both aligned files kept, each found by path."""
    s = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    loop = np.column_stack([200 * np.cos(s), 120 * np.sin(2 * s), s + np.pi / 2])
    loop = np.concatenate([np.repeat(loop[:1], 20, axis=0), loop])
    moved = compose(np.array([5.0, -3.0, 0.1]), loop)
    paths = [tmp_path / day / "gt.txt" for day in ("mon", "tue", "wed")]
    for path, poses in zip(paths, (loop, moved, moved), strict=True):
        write_kitti_poses(path, poses)
    out = tmp_path / "aligned"
    assert run(["align", *map(str, paths), "--out", str(out)]) == 0
    summary = json.loads((out / "alignment.json").read_text())
    assert [summary["map_poses"], *(q["poses"] for q in summary["queries"])] == [
        "gt_aligned.txt", "gt-2_aligned.txt", "gt-3_aligned.txt",
    ]  # fmt: skip
    map_poses = read_aligned_poses(out / "alignment.json", "gt", len(loop), paths[0])
    query_poses = read_aligned_poses(out / "alignment.json", "gt", len(loop), paths[1])
    start = summary["map_start"]
    np.testing.assert_allclose(map_poses[start:, :2], loop[start:, :2], atol=1e-9)  # its own
    np.testing.assert_allclose(query_poses[start:, :2], loop[start:, :2], atol=0.05)
    with pytest.raises(DataError, match="3 of its traversals named 'gt'"):
        read_aligned_poses(out / "alignment.json", "gt", len(loop))
    with pytest.raises(DataError, match="none of its traversals named 'gt' match"):
        read_aligned_poses(out / "alignment.json", "gt", len(loop), tmp_path / "elsewhere")


def test_align_refuses_an_output_folder_inside_a_sequence_or_not_its_own(tmp_path, capsys):
    ts = np.arange(1, 4, dtype=np.int64)
    write_oxford(tmp_path / "seq", ts, np.zeros((3, 16, 50), np.uint8))
    write_kitti_poses(tmp_path / "a.txt", np.zeros((3, 3)))
    assert run(["align", str(tmp_path / "a.txt"), str(tmp_path / "a.txt"), "--out",
                str(tmp_path / "seq" / "aligned")]) == 1  # fmt: skip
    assert "lies inside the sequence" in " ".join(capsys.readouterr().err.split())
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "a_aligned.txt").write_text("my own poses")
    assert run(["align", str(tmp_path / "a.txt"), str(tmp_path / "a.txt"), "--out",
                str(tmp_path / "mine")]) == 1  # fmt: skip
    assert "--force" in " ".join(capsys.readouterr().err.split())
    assert (tmp_path / "mine" / "a_aligned.txt").read_text() == "my own poses"


def test_read_aligned_poses_names_a_missing_or_broken_alignment(tmp_path):
    with pytest.raises(DataError, match="alignment file not found: .*absent.json"):
        read_aligned_poses(tmp_path / "absent.json", "a", 10)
    (tmp_path / "alignment.json").write_text("{not json")
    with pytest.raises(DataError, match="alignment.json is not readable JSON"):
        read_aligned_poses(tmp_path / "alignment.json", "a", 10)
    (tmp_path / "alignment.json").write_text(json.dumps({"map": "a", "queries": []}))
    with pytest.raises(DataError, match="not an alignment.json of lookaround align: 'map_start'"):
        read_aligned_poses(tmp_path / "alignment.json", "a", 10)
