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
