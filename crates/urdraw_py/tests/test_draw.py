"""urdraw.draw_t draws the T as `urdraw draw t` does: the same run record, the same states."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import urdraw

REPO = pathlib.Path(__file__).resolve().parents[3]


def urdraw_binary():
    path = pathlib.Path(os.environ.get("URDRAW_BIN", REPO / "target" / "debug" / "urdraw"))
    assert path.exists(), f"{path} is missing: build the CLI first (cargo build -p urdraw_cli), or set URDRAW_BIN"
    return path


@pytest.mark.parametrize("method", ["ik", "rr", "jt"])
def test_draw_t_equals_the_cli_run(method, tmp_path):
    out = tmp_path / "t"
    subprocess.run(
        [urdraw_binary(), "draw", "t", "--method", method, "--out", out, "--quiet"],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    record, states = urdraw.draw_t(method)
    cli = json.loads((out / "summary.json").read_text())["runs"][0]
    assert record == cli
    assert record["status"] == "ok" and record["ink_strokes"] == 2
    # The pen pressed 1 mm into the surface its board implies: 0.5 N, every stroke inked.
    assert record["ink_coverage"] > 0.995 and 0.45 < record["min_contact_force_n"] <= 0.5
    cli_states = np.array(
        [
            [e["t"], *e["q"]]
            for e in map(json.loads, (out / method / "run.jsonl").read_text().splitlines())
            if e["event"] == "state"
        ]
    )
    assert states.shape == cli_states.shape and states.shape[1] == 7
    assert np.array_equal(states, cli_states)


def test_draw_t_refuses_bad_arguments():
    with pytest.raises(ValueError, match="method: `xy` is not ik, rr or jt"):
        urdraw.draw_t("xy")
    with pytest.raises(ValueError, match="lift_mm"):
        urdraw.draw_t(lift_mm=1e308)
    with pytest.raises(ValueError, match="start_joints: joint 1"):
        urdraw.draw_t(start_joints=[9, 0, 0, 0, 0, 0])


@pytest.mark.parametrize("frame", ["base", "base_link", "table"])
def test_frames_are_the_clis(frame):
    q = [0.3, -1.2, 1.4, -1.6, -1.5, 0.7]
    out = subprocess.run(
        [urdraw_binary(), "fk", *map(str, q), "--frame", frame, "--json"],
        check=True,
        capture_output=True,
        text=True,
    )
    cli = np.array(json.loads(out.stdout)["pose"])
    model = urdraw.Model("ur5")
    assert np.abs(model.fk(q, frame=frame) - cli).max() < 1e-12
    # IK of that pose in that frame finds q again.
    near = model.ik_nearest(cli, q, frame=frame)
    assert near is not None and np.abs(near - q).max() < 1e-9
    sols, valid = model.ik(cli, frame=frame)
    assert np.abs(sols[valid] - q).max(axis=1).min() < 1e-9
    with pytest.raises(ValueError, match="frame: `world` is not base, base_link or table"):
        model.fk(q, frame="world")
