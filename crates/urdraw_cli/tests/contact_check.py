"""Independent measures of the pen's contact in a urdraw run directory, for the CLI tests.

usage: contact_check.py RUN_DIR METHOD [--surface SPEC] [--press-mm P] [--pen-spring S]
                        [--max-force-n F] [--reference-board JSON] [--pen-force-n F]

From the recorded 500 Hz states alone (this file's and motion_check.py's numpy forward
kinematics from summary.json's D-H numbers) and the SPEC as the CLI documents it — the true
surface relative to the surface the reference board implies (the board of summary.json's
setup, or --reference-board's: a 4x4 base_from_board, or `urdraw paths --json`'s board), offset along its normal, tilted about an
axis in its plane through its origin, bowed by bow*(1 - d^2/R^2) — it computes each state's
contact force through the pen's spring (TRAVEL_MM,N_PER_MM, rigid 100 N/mm beyond; or
`rigid`) and prints one JSON object:
- max_force_error_n: the largest difference from the recorded f_n;
- coverage: inked pen-tip path (consecutive stroke states both at >= 0.2 N) over the planned
  pen-down length; contact_lost_m; min_force_n / max_force_n over the stroke states, and
  min_force_after_contact_n (each stroke's states from its first inking one on);
- force_within_0_3_n_fraction (with --pen-force-n F): over the stroke states from each
  stroke's first one within 0.3 N of F (where force mode confirms contact), the fraction
  within 0.3 N of F;
- first_over_max: the index of the first state over --max-force-n (null if none), states,
  and commands_after_last_state (commands logged after the last recorded state's time).
"""

import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from motion_check import Arm, load, states_of, strokes_of  # noqa: E402

INK_N = 0.2
RIGID = 100_000.0


def arg(name, default):
    if name in sys.argv:
        return sys.argv[sys.argv.index(name) + 1]
    return default


def parse_spec(text):
    spec = {"offset_mm": 0.0, "tilt_deg": 0.0, "tilt_axis_deg": 0.0, "bow_mm": 0.0, "bow_radius_mm": 100.0}
    for pair in filter(None, (p.strip() for p in text.split(","))):
        k, v = pair.split("=")
        spec[k.strip()] = float(v)
    return spec


def rotation(axis, angle):
    """Rodrigues: a right-handed rotation by angle about the unit axis."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * (k @ k)


def spring_force(pen, x):
    if x <= 0:
        return 0.0
    if pen == "rigid":
        return RIGID * x
    travel, k = pen
    return k * x if x <= travel else k * travel + RIGID * (x - travel)


def main():
    run_dir, method = sys.argv[1], sys.argv[2]
    spec = parse_spec(arg("--surface", ""))
    press = float(arg("--press-mm", "1")) * 1e-3
    spring = arg("--pen-spring", "5,0.5")
    pen = "rigid" if spring == "rigid" else tuple(
        v * s for v, s in zip(map(float, spring.split(",")), (1e-3, 1e3))
    )
    max_force = float(arg("--max-force-n", "20"))
    summary, events = load(run_dir, method)
    setup = summary["setup"]
    arm = Arm(setup)
    reference = json.loads(arg("--reference-board", json.dumps(setup["base_from_board"])))
    if isinstance(reference, dict):  # `urdraw paths --json`'s board
        r0 = np.column_stack([reference["x_axis"], reference["y_axis"], reference["normal"]])
        o0 = np.array(reference["origin_m"])
    else:
        reference = np.array(reference)
        r0, o0 = reference[:3, :3], reference[:3, 3]
    # The implied surface: the reference plane moved press along its normal; then the SPEC.
    axis_angle = math.radians(spec["tilt_axis_deg"])
    axis = np.array([math.cos(axis_angle), math.sin(axis_angle), 0.0])
    r = r0 @ rotation(axis, math.radians(spec["tilt_deg"]))
    o = o0 + r0[:, 2] * (press + spec["offset_mm"] * 1e-3)
    bow, radius = spec["bow_mm"] * 1e-3, spec["bow_radius_mm"] * 1e-3

    def force(tip):
        p = r.T @ (tip - o)
        height = bow * (1 - (p[0] ** 2 + p[1] ** 2) / radius**2)
        return spring_force(pen, height - p[2])

    t, q = states_of(events)
    recorded = [e.get("f_n") for e in events if e["event"] == "state"]
    tips = np.array([arm.pen(x) for x in q])
    forces = np.array([force(p) for p in tips])
    errors = [abs(f - g) for f, g in zip(forces, recorded) if g is not None]
    first_over = next((i for i, f in enumerate(forces) if f > max_force), None)
    t_last = float(t[-1])
    commands_after = sum(1 for e in events if e["event"] == "command" and e["t"] > t_last + 1e-9)

    strokes = strokes_of(summary, events)
    planned = sum(
        float(np.linalg.norm(np.diff(s["points"], axis=0), axis=1).sum()) for s in strokes
    )
    # Strokes the run never reached count as planned, not inked.
    planned = max(planned, summary["runs"][0]["pen_down_length_m"] if summary["runs"] else 0.0)
    # Ink measured along the plan: each stroke state placed on its planned polyline by
    # projection (arc length from the stroke's start); the planned length between two
    # consecutive states is inked when both press with at least 0.2 N.
    inked = lost = 0.0
    pen_force = float(arg("--pen-force-n", "nan"))
    pen_force = None if math.isnan(pen_force) else pen_force
    held_total = held_within = 0
    down_forces, after_contact = [], []
    per_stroke = []
    for s in strokes:
        pts = s["points"]
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        starts = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])

        # The pen goes along the stroke: each state is projected onto the segments from the
        # last one's onward (a few ahead), so a stroke that crosses itself is not confused.
        current = [0]

        def along(p):
            window = range(current[0], min(current[0] + 50, len(seg)))
            found = []
            for j in window:
                a, d, n = pts[j], seg[j], lengths[j]
                u = 0.0 if n == 0 else min(max((p - a) @ d / (n * n), 0.0), 1.0)
                found.append((float(np.linalg.norm(a + d * u - p)), j, starts[j] + u * n))
            if not found:
                return float(lengths.sum())
            nearest = min(f[0] for f in found)
            # The first segment within a micrometre of the nearest: a stroke that returns to
            # a point it passed (a closed loop) is taken where the pen is now.
            _, at, pos = next(f for f in found if f[0] <= nearest + 1e-6)
            current[0] = at
            return pos

        idx = np.nonzero((t >= s["t0"] - 1e-9) & (t <= s["t1"] + 1e-9))[0]
        if pen_force is not None:
            # Force mode: the stroke starts where contact is confirmed, its first tick within
            # the tolerance of the force asked for.
            near = [i for i in idx if abs(forces[i] - pen_force) <= 0.3]
            held_idx = [i for i in idx if near and i >= near[0]]
            held_total += len(held_idx)
            held_within += sum(1 for i in held_idx if abs(forces[i] - pen_force) <= 0.3)
        touched = False
        stroke_inked = 0.0
        previous = None
        for i in idx:
            here = along(tips[i])
            if previous is not None:
                d = abs(here - previous[0])
                if previous[1] >= INK_N and forces[i] >= INK_N:
                    inked += d
                    stroke_inked += d
                else:
                    lost += d
            previous = (here, forces[i])
            down_forces.append(forces[i])
            touched = touched or forces[i] >= INK_N
            if touched:
                after_contact.append(forces[i])
        per_stroke.append((float(lengths.sum()), stroke_inked))
    print(
        json.dumps(
            {
                "max_force_error_n": max(errors) if errors else None,
                "recorded_states_with_force": len(errors),
                "states": len(t),
                "coverage": inked / planned if planned > 0 else None,
                "contact_lost_m": lost,
                "min_force_n": min(down_forces) if down_forces else None,
                "max_force_n": max(down_forces) if down_forces else None,
                "min_force_after_contact_n": min(after_contact) if after_contact else None,
                "max_force_after_contact_n": max(after_contact) if after_contact else None,
                "first_over_max": first_over,
                "max_force_any_n": float(forces.max()),
                "commands_after_last_state": commands_after,
                "per_stroke_planned_inked_m": per_stroke,
                "force_within_0_3_n_fraction": held_within / held_total if held_total else None,
            }
        )
    )


if __name__ == "__main__":
    main()
