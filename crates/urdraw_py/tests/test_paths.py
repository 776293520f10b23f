"""urdraw.paths gives the strokes `urdraw paths KIND --json` gives, in the same order, and
urdraw.draw draws them as `urdraw draw KIND` does."""

import json
import math
import struct
import subprocess
import zlib

import numpy as np
import pytest

import urdraw
from test_draw import urdraw_binary

SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="100" height="60" viewBox="0 0 100 60">
  <rect x="10" y="10" width="40" height="30" fill="none" stroke="black"/>
  <circle cx="75" cy="30" r="15" fill="none" stroke="black"/>
  <path d="M 5 55 C 30 40, 60 70, 95 50" fill="none" stroke="black"/>
</svg>
"""

PENS = """<svg xmlns="http://www.w3.org/2000/svg" width="120" height="80" viewBox="0 0 120 80">
  <rect x="5" y="5" width="30" height="30" fill="none" stroke="#1f77b4"/>
  <circle cx="60" cy="20" r="14" fill="none" stroke="#d62728"/>
  <path d="M 80 10 L 110 30" fill="none" stroke="#2ca02c"/>
  <rect x="5" y="45" width="30" height="30" fill="none" stroke="#1f77b4"/>
  <circle cx="60" cy="60" r="14" fill="none" stroke="#d62728"/>
</svg>
"""

SPLINE = [[-0.45, 0.10, 0.30], [-0.40, 0.16, 0.30], [-0.34, 0.12, 0.30], [-0.30, 0.18, 0.30], [-0.26, 0.11, 0.30]]


def write_png(path, pixels):
    """A grayscale 8-bit PNG of `pixels` (rows of 0-255), with the standard library only."""
    height, width = pixels.shape
    raw = b"".join(b"\x00" + bytes(row) for row in pixels.astype(np.uint8))

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    )


def picture(path):
    """A dark disk and a dark square on white: two closed outlines."""
    y, x = np.mgrid[0:120, 0:160]
    dark = ((x - 45) ** 2 + (y - 60) ** 2 < 30**2) | ((x > 95) & (x < 145) & (y > 35) & (y < 85))
    write_png(path, np.where(dark, 20, 230))
    return path


def cli_paths(tmp_path, args):
    out = tmp_path / "paths.json"
    subprocess.run([urdraw_binary(), "paths", *args, "--json", out], check=True, stdout=subprocess.DEVNULL)
    return json.loads(out.read_text())["strokes_m"]


def assert_same_strokes(python_mm, cli_m):
    assert len(python_mm) == len(cli_m) > 0
    for k, (ours, theirs) in enumerate(zip(python_mm, cli_m)):
        theirs = np.array(theirs)
        assert ours.shape == theirs.shape and ours.shape[1] == 2, f"stroke {k}: {ours.shape} vs {theirs.shape}"
        assert ours.dtype == np.float64
        assert np.abs(ours / 1e3 - theirs).max() < 1e-12, f"stroke {k}"


@pytest.mark.parametrize(
    "kind, options, flags",
    [
        ("image", {}, []),
        ("image", {"threshold": 128, "smooth_px": 0, "size_mm": (80, 60)}, ["--threshold", "128", "--smooth-px", "0", "--size-mm", "80,60"]),
        ("image", {"style": "hatch", "levels": 2, "pitch_mm": 1.2}, ["--style", "hatch", "--levels", "2", "--pitch-mm", "1.2"]),
        ("image", {"style": "stipple", "dots": 150, "blur_px": 2}, ["--style", "stipple", "--dots", "150", "--blur-px", "2"]),
        ("svg", {}, []),
        ("svg", {"tolerance_mm": 0.02, "margin_mm": 10, "merge_mm": 0}, ["--tolerance-mm", "0.02", "--margin-mm", "10", "--merge-mm", "0"]),
        ("pens", {}, []),
        ("pens", {"pen": "#D62728"}, ["--pen", "#D62728"]),
        ("text", {}, []),
        ("text", {"height_mm": 12, "every": 2, "simplify_mm": 0}, ["--height-mm", "12", "--every", "2", "--simplify-mm", "0"]),
        ("spline", {}, []),
        ("spline", {"through": True, "spacing_mm": 2.5}, ["--through", "--spacing", "2.5"]),
    ],
)
def test_paths_equal_the_clis(kind, options, flags, tmp_path):
    if kind == "image":
        source = picture(tmp_path / "disk.png")
        cli = cli_paths(tmp_path, [kind, source, *flags])
    elif kind in ("svg", "pens"):
        source = tmp_path / "shapes.svg"
        source.write_text(SVG if kind == "svg" else PENS)
        kind = "svg"
        cli = cli_paths(tmp_path, [kind, source, *flags])
    elif kind == "text":
        source = "Hi, UR5!\nurdraw"
        cli = cli_paths(tmp_path, [kind, source, *flags])
    else:
        source = np.array(SPLINE)
        points = tmp_path / "points.txt"
        points.write_text("".join(",".join(map(repr, p)) + "\n" for p in SPLINE))
        cli = cli_paths(tmp_path, [kind, "--points", points, *flags])
    strokes = urdraw.paths(kind, source, **options)
    assert isinstance(strokes, list)
    assert_same_strokes(strokes, cli)


def test_paths_on_a_taught_board_from_given_joints(tmp_path):
    board = [[-0.40, 0.05, 0.25], [-0.30, 0.05, 0.25], [-0.40, 0.15, 0.30]]
    start = [2.0, -1.2, 1.5, -1.9, -1.57, 0.4]
    flags = ["--board", ";".join(",".join(map(str, p)) for p in board), "--start-joints", ",".join(map(str, start))]
    cli = cli_paths(tmp_path, ["text", "AB", *flags])
    assert_same_strokes(urdraw.paths("text", "AB", board=board, start_joints=start), cli)


def close(a, b, path="record"):
    """`a` is `b` up to what a last-bit change in a stroke point moves: `paths` gives board mm
    and `draw` takes them back to metres, so a point may differ from the CLI's by an ulp, and
    a move's duration, rounded to whole 2 ms ticks, by a tick. Text, counts of waypoints and
    strokes, and the status are equal."""
    key = path.rsplit(".", 1)[-1]
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), f"{path}: {sorted(a)} vs {sorted(b)}"
        for k in a:
            close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), f"{path}: lengths"
        for i, (x, y) in enumerate(zip(a, b)):
            close(x, y, f"{path}[{i}]")
    elif isinstance(a, str) or a is None or isinstance(a, bool):
        assert a == b, f"{path}: {a!r} vs {b!r}"
    elif key == "iterations":
        assert abs(a - b) <= max(2, 0.001 * b), f"{path}: {a} vs {b}"
    elif key.endswith("_s"):
        assert abs(a - b) <= 0.0101, f"{path}: {a} vs {b} s"
    elif key == "d_so3":
        assert abs(a - b) < 1e-12, f"{path}: {a} vs {b}"
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, rel_tol=0.01, abs_tol=1e-6), f"{path}: {a} vs {b}"
    else:
        assert a == b, f"{path}: {a!r} vs {b!r}"


@pytest.mark.parametrize("method", ["ik", "rr"])
def test_draw_of_the_paths_is_the_clis_draw(method, tmp_path):
    png = picture(tmp_path / "disk.png")
    out = tmp_path / "run"
    subprocess.run(
        [urdraw_binary(), "draw", "image", png, "--method", method, "--out", out, "--quiet"],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    cli = json.loads((out / "summary.json").read_text())["runs"][0]
    # The pen hops 3 mm between strokes unless told otherwise, in both.
    record, states = urdraw.draw(urdraw.paths("image", png), method)
    close(record, cli)
    assert record["status"] == "ok" and record["ink_strokes"] == 2
    assert [w["name"] for w in record["waypoints"]] == [w["name"] for w in cli["waypoints"]]
    cli_states = np.array(
        [
            [e["t"], *e["q"]]
            for e in map(json.loads, (out / method / "run.jsonl").read_text().splitlines())
            if e["event"] == "state"
        ]
    )
    # The same motion, give or take a few ticks.
    assert abs(len(states) - len(cli_states)) <= 10
    n = min(len(states), len(cli_states))
    assert np.abs(states[:200, 1:] - cli_states[:200, 1:]).max() < 1e-9, "the same approach"
    assert np.abs(states[n - 1, 1:] - cli_states[n - 1, 1:]).max() < 1e-3, "the same end"


def test_draw_draws_strokes_where_they_are():
    square = np.array([[20.0, 20.0], [60.0, 20.0], [60.0, 60.0], [20.0, 60.0], [20.0, 20.0]])
    record, states = urdraw.draw([square], pen_up_mm=20)
    assert record["status"] == "ok" and record["ink_strokes"] == 1
    assert record["max_stroke_deviation_m"] < 1e-4
    assert states.shape[1] == 7 and states.shape[0] > 100
    assert np.all(np.diff(states[:, 0]) > 0), "time runs forward"


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="kind: `png` is not image, svg, text or spline"):
        urdraw.paths("png", "x.png")
    with pytest.raises(ValueError, match="tolerance_mm: an option of kind svg, not text"):
        urdraw.paths("text", "A", tolerance_mm=0.1)
    with pytest.raises(ValueError, match="size_mm width: 1e308 mm is outside 1–2000 mm"):
        urdraw.paths("text", "A", size_mm=(1e308, 10))
    with pytest.raises(ValueError, match="source: cannot read"):
        urdraw.paths("image", "/nonexistent/picture.png")
    with pytest.raises(ValueError, match="style: `tone` is not edges, hatch or stipple"):
        urdraw.paths("image", "x.png", style="tone")
    with pytest.raises(ValueError, match="dots: an option of kind image, not text"):
        urdraw.paths("text", "A", dots=10)
    with pytest.raises(ValueError, match="pen: an option of kind svg, not text"):
        urdraw.paths("text", "A", pen="#000000")
    with pytest.raises(ValueError, match=r"the text's characters: 6 is over the limit of 5 \(raise it with max_glyphs=\)"):
        urdraw.paths("text", "ABCDEF", max_glyphs=5)
    with pytest.raises(ValueError, match="max_points"):
        urdraw.paths("text", "ABCDEF", max_points=10)
    with pytest.raises(ValueError, match="board: expected 2 or 3 points"):
        urdraw.paths("text", "A", board=[[0, 0, 0]])
    with pytest.raises(ValueError, match="source: a cubic spline needs at least 4 control points, got 2"):
        urdraw.paths("spline", [[0, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match=r"strokes\[1\]: expected shape \(K, 2\)"):
        urdraw.draw([np.zeros((3, 2)), np.zeros((3, 3))])
    with pytest.raises(ValueError, match=r"strokes\[0\]: 1e\+?308 mm is off any board"):
        urdraw.draw([[[1e308, 0.0], [0.0, 0.0]]])
    with pytest.raises(ValueError, match="strokes: nothing to draw"):
        urdraw.draw([])
    with pytest.raises(ValueError, match="method: `xy` is not ik, rr or jt"):
        urdraw.draw([[[0.0, 0.0], [10.0, 0.0]]], "xy")


def test_a_board_out_of_reach_is_named():
    far = [[3.0, 0.0, 0.2], [3.1, 0.0, 0.2]]
    with pytest.raises(ValueError, match=r"board: no start above the board origin, \(3\.0000, 0\.0000, 0\.2030\) m in base"):
        urdraw.paths("text", "A", board=far)
    with pytest.raises(ValueError, match=r"board: no start above the board origin"):
        urdraw.draw([[[0.0, 0.0], [10.0, 0.0]]], board=far)
