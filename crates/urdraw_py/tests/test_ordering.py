"""urdraw's stroke order against vpype's `linesort --two-opt` (PyPI vpype 1.x, installed by
./scripts/test) on the same strokes: the pen-up travel between strokes (vpype's measure) of
urdraw's order, and of vpype's order of the same strokes shuffled, for a text, an SVG, a
traced picture and a stippled one. The figures are printed (pytest -s)."""

import pathlib
import subprocess
import sys

import numpy as np
import pytest

import urdraw
from test_paths import write_png

try:
    import vpype
except ImportError as missing:
    raise ImportError("vpype is missing: ./scripts/test installs vpype==1.15.0 in .venv") from missing


def between(lines):
    """Pen-up travel between consecutive strokes (from each one's end to the next's start)."""
    return float(sum(abs(b[0] - a[-1]) for a, b in zip(lines[:-1], lines[1:])))


def vpype_order(lines, tmp_path):
    """vpype's `linesort --two-opt` of `lines` (complex, mm), read back in its order."""
    source, sorted_ = tmp_path / "in.svg", tmp_path / "out.svg"
    with open(source, "w") as f:
        vpype.write_svg(f, vpype.Document(vpype.LineCollection(lines)))
    subprocess.run(
        [pathlib.Path(sys.executable).parent / "vpype", "read", source, "linesort", "--two-opt", "write", sorted_],
        check=True,
        capture_output=True,
    )
    document = vpype.read_multilayer_svg(str(sorted_), 0.01)
    return [line for layer in document.layers.values() for line in layer]


def svg_of_shapes(path):
    """An SVG of 150 seeded random circles, rectangles and open curves."""
    rng = np.random.default_rng(22)
    shapes = []
    for k in range(150):
        x, y = rng.uniform(5, 195, 2)
        if k % 3 == 0:
            shapes.append(f'<circle cx="{x:.2f}" cy="{y:.2f}" r="{rng.uniform(1, 6):.2f}"/>')
        elif k % 3 == 1:
            w, h = rng.uniform(2, 12, 2)
            shapes.append(f'<rect x="{x:.2f}" y="{y:.2f}" width="{w:.2f}" height="{h:.2f}"/>')
        else:
            dx, dy = rng.uniform(-15, 15, 2)
            shapes.append(f'<path d="M {x:.2f} {y:.2f} q {dx:.2f} {-dy:.2f} {2 * dx:.2f} {dy:.2f}"/>')
    path.write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="200" height="200" viewBox="0 0 200 200">'
        f'<g fill="none" stroke="black">{"".join(shapes)}</g></svg>'
    )
    return path


def traced_picture(path):
    """A grey picture of 60 seeded random discs and bars: a few hundred traced outlines."""
    rng = np.random.default_rng(7)
    y, x = np.mgrid[0:400, 0:500]
    grey = np.full((400, 500), 230.0)
    for _ in range(60):
        cx, cy, r = rng.uniform(0, 500), rng.uniform(0, 400), rng.uniform(4, 30)
        grey[(x - cx) ** 2 + (y - cy) ** 2 < r * r] = rng.uniform(10, 120)
    for _ in range(20):
        x0, y0 = rng.uniform(0, 480), rng.uniform(0, 380)
        grey[(x > x0) & (x < x0 + rng.uniform(5, 60)) & (y > y0) & (y < y0 + 6)] = 40
    write_png(path, grey)
    return path


CASES = {
    "text": lambda tmp: urdraw.paths("text", "The quick brown fox\\njumps over the lazy dog\\n0123456789"),
    "svg": lambda tmp: urdraw.paths("svg", svg_of_shapes(tmp / "shapes.svg")),
    "traced picture": lambda tmp: urdraw.paths("image", traced_picture(tmp / "discs.png")),
    "stippled picture": lambda tmp: urdraw.paths(
        "image", traced_picture(tmp / "discs.png"), style="stipple", dots=1500
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_urdraws_order_travels_less_than_vpypes_two_opt(case, tmp_path):
    strokes = CASES[case](tmp_path)
    lines = [s[:, 0] + 1j * s[:, 1] for s in strokes]
    ours = between(lines)
    # vpype orders the same strokes from scratch: shuffled and some reversed (seeded), a dot
    # (a tap) as a line of 1 µm, which vpype keeps (it drops lines of no length).
    rng = np.random.default_rng(5)
    shuffled = [lines[k][::-1] if rng.random() < 0.5 else lines[k] for k in rng.permutation(len(lines))]
    shuffled = [np.array([l[0], l[0] + 1e-3]) if len(l) == 1 else l for l in shuffled]
    theirs = between(vpype_order(shuffled, tmp_path))
    ratio = ours / theirs
    print(f"{case}: {len(lines)} strokes, pen-up {ours:.1f} mm, vpype's {theirs:.1f} mm, ratio {ratio:.3f}")
    # Measured (2026-12-24): 0.998, 0.950, 0.959, 0.986; the 0.9 is below what any
    # order can do on some drawings (docs/drawing.md, "Ordering").
    assert ratio <= 1.0, f"{case}: urdraw {ours:.1f} mm against vpype's {theirs:.1f} mm ({ratio:.3f})"
