//! `urdraw` for Python: the kinematics of `urdraw_kin` over numpy arrays (batched FK, all
//! eight IK branches, the nearest solution, body and spatial Jacobians), every batch computed
//! with the GIL released. Built by maturin into the wheel `urdraw` (module `urdraw._urdraw`,
//! re-exported by `urdraw/__init__.py`).
//!
//! Inputs are converted with `numpy.ascontiguousarray(x, dtype=float64)`; a wrong shape, a
//! value that is not a number, a non-finite number or a matrix that is not a rigid transform
//! raises `ValueError` naming the argument (and the row of a batch). Nothing panics on input.

mod drawing;

use numpy::{PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use urdraw_kin::ik::{self, Branch, Elbow, Shoulder, Wrist};
use urdraw_kin::jacobian::spatial_jacobian;
use urdraw_kin::{
    Base, DhModel, JointVector, Pose, Tcp, Tool0, UrModel, fk_batch, ik_batch, jacobian_batch,
};

/// How far a pose matrix may be from a rigid transform (Frobenius norm of RᵀR − I).
const POSE_TOLERANCE: f64 = 1e-6;

/// The eight branches in code order: bit 2 shoulder left, bit 1 elbow down, bit 0 wrist down.
const BRANCHES: [&str; 8] = [
    "shoulder_right/elbow_up/wrist_up",
    "shoulder_right/elbow_up/wrist_down",
    "shoulder_right/elbow_down/wrist_up",
    "shoulder_right/elbow_down/wrist_down",
    "shoulder_left/elbow_up/wrist_up",
    "shoulder_left/elbow_up/wrist_down",
    "shoulder_left/elbow_down/wrist_up",
    "shoulder_left/elbow_down/wrist_down",
];

fn code(b: &Branch) -> usize {
    usize::from(b.shoulder == Shoulder::Left) << 2
        | usize::from(b.elbow == Elbow::Down) << 1
        | usize::from(b.wrist == Wrist::Down)
}

fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// `x` as a C-contiguous float64 array, or a ValueError naming `what`.
fn floats<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    // A C-contiguous float64 array as it is (no call into numpy: the fast path of a single
    // query); anything else through numpy.ascontiguousarray.
    if let Ok(array) = x.downcast::<PyArrayDyn<f64>>()
        && array.is_c_contiguous()
    {
        let read = array.readonly();
        if let Some(v) = read.as_slice()?.iter().find(|v| !v.is_finite()) {
            return Err(value_error(format!("{what}: {v} is not a finite number")));
        }
        return Ok(read);
    }
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let array = py
        .import("numpy")?
        .call_method("ascontiguousarray", (x,), Some(&kwargs))
        .map_err(|e| value_error(format!("{what}: not an array of numbers ({e})")))?;
    let array = array
        .downcast_into::<PyArrayDyn<f64>>()
        .map_err(|_| value_error(format!("{what}: not a float64 array")))?;
    let read = array.readonly();
    if let Some(v) = read.as_slice()?.iter().find(|v| !v.is_finite()) {
        return Err(value_error(format!("{what}: {v} is not a finite number")));
    }
    Ok(read)
}

/// How many configurations or poses a batch call hands to `urdraw_kin`'s batches at a time:
/// their scratch buffers stay small (no page faults of fresh megabytes on every call).
const CHUNK: usize = 256;

/// `rows` in [`CHUNK`]s.
fn chunks_of(rows: std::ops::Range<usize>) -> impl Iterator<Item = std::ops::Range<usize>> {
    let end = rows.end;
    rows.step_by(CHUNK)
        .map(move |start| start..end.min(start + CHUNK))
}

/// Rows from which a batch is split among the cores (below, starting a thread costs more
/// than it saves).
const PARALLEL_ROWS: usize = 4096;

/// `work(rows, out)` over rows `0..n`, a large batch in one part per core (each at least
/// half of [`PARALLEL_ROWS`]), `out` (`width` values a row) split with the rows. The parts
/// are independent: the answer is the same whatever the number of cores.
fn in_parts<T: Send>(
    n: usize,
    out: &mut [T],
    width: usize,
    work: &(dyn Fn(std::ops::Range<usize>, &mut [T]) + Sync),
) {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let parts = if n >= PARALLEL_ROWS {
        cores.min(n / (PARALLEL_ROWS / 2)).max(1)
    } else {
        1
    };
    let per_part = n.div_ceil(parts).max(1);
    std::thread::scope(|scope| {
        let mut rest = out;
        let mut start = 0;
        while start < n {
            let end = n.min(start + per_part);
            let (part, tail) = std::mem::take(&mut rest).split_at_mut((end - start) * width);
            rest = tail;
            if end == n {
                work(start..end, part);
            } else {
                scope.spawn(move || work(start..end, part));
            }
            start = end;
        }
    });
}

/// The joints of rows `range` of a `(N, 6)` array, into `q` (cleared first).
fn joints_into(q: &mut Vec<JointVector>, data: &[f64], range: std::ops::Range<usize>) {
    q.clear();
    q.extend(range.map(|i| joints(data, i)));
}

/// The hints of poses `range`: one per pose, or the one for all (`ik_batch`'s rule).
fn hints_of(hints: &[JointVector], range: std::ops::Range<usize>) -> &[JointVector] {
    if hints.len() > 1 {
        &hints[range]
    } else {
        hints
    }
}

/// The rows of a `(k,)` or `(N, k)` array: `(data, N, batched)`.
fn rows<'a>(
    a: &'a PyReadonlyArrayDyn<'_, f64>,
    k: usize,
    what: &str,
) -> PyResult<(&'a [f64], usize, bool)> {
    let shape = a.shape();
    let data = a.as_slice()?;
    match shape {
        [n] if *n == k => Ok((data, 1, false)),
        [n, m] if *m == k => Ok((data, *n, true)),
        _ => Err(value_error(format!(
            "{what}: expected shape ({k},) or (N, {k}), got {shape:?}"
        ))),
    }
}

/// The matrices of a `(4, 4)` or `(N, 4, 4)` array.
fn matrices<'a>(
    a: &'a PyReadonlyArrayDyn<'_, f64>,
    what: &str,
) -> PyResult<(&'a [f64], usize, bool)> {
    let shape = a.shape();
    let data = a.as_slice()?;
    match shape {
        [4, 4] => Ok((data, 1, false)),
        [n, 4, 4] => Ok((data, *n, true)),
        _ => Err(value_error(format!(
            "{what}: expected shape (4, 4) or (N, 4, 4), got {shape:?}"
        ))),
    }
}

/// Six numbers of shape `(6,)`, or a ValueError naming `what`.
fn six(py: Python<'_>, x: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; 6]> {
    let a = floats(py, x, what)?;
    let (data, _, batched) = rows(&a, 6, what)?;
    if batched {
        return Err(value_error(format!("{what}: expected shape (6,)")));
    }
    let mut out = [0.0; 6];
    out.copy_from_slice(data);
    Ok(out)
}

fn joints(data: &[f64], i: usize) -> JointVector {
    JointVector::from_column_slice(&data[6 * i..6 * i + 6])
}

/// Pose `i` of a batch: checked to be a rigid transform within [`POSE_TOLERANCE`] (last row
/// `[0 0 0 1]`, RᵀR = I, det R > 0) and used as given (the IK is exact for the matrix passed).
fn pose_of(
    data: &[f64],
    i: usize,
    what: &str,
    batched: bool,
    base_from_frame: Option<&nalgebra::Matrix4<f64>>,
) -> PyResult<Pose<Base, Tcp>> {
    // Row-major (numpy's C order) into nalgebra's column-major matrix, then into `base`.
    let given = nalgebra::Matrix4::from_row_slice(&data[16 * i..16 * i + 16]);
    let m = base_from_frame.map_or(given, |b| b * given);
    let r: nalgebra::Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let last_row =
        (m[(3, 0)].abs() + m[(3, 1)].abs() + m[(3, 2)].abs()).max((m[(3, 3)] - 1.0).abs());
    let orthonormal = (r.transpose() * r - nalgebra::Matrix3::identity()).norm();
    if last_row > POSE_TOLERANCE || orthonormal > POSE_TOLERANCE || r.determinant() <= 0.0 {
        // The library's check names what is wrong.
        return Pose::try_from_matrix(&m, POSE_TOLERANCE).map_err(|e| {
            let at = if batched {
                format!("{what}[{i}]")
            } else {
                what.to_string()
            };
            value_error(format!("{at}: {e}"))
        });
    }
    Ok(Pose::from_parts(
        nalgebra::Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        nalgebra::Rotation3::from_matrix_unchecked(r),
    ))
}

/// `m` into `cell` (16 values), row-major.
fn write_matrix(cell: &mut [f64], m: &nalgebra::Matrix4<f64>) {
    for (k, value) in cell.iter_mut().enumerate() {
        *value = m[(k / 4, k % 4)];
    }
}

/// A pose's homogeneous matrix into `cell` (16 values), row-major.
fn write_pose<A: urdraw_kin::Frame, B: urdraw_kin::Frame>(cell: &mut [f64], pose: &Pose<A, B>) {
    let (r, t) = (pose.rotation_matrix(), pose.translation());
    cell.copy_from_slice(&[
        r[(0, 0)],
        r[(0, 1)],
        r[(0, 2)],
        t.x,
        r[(1, 0)],
        r[(1, 1)],
        r[(1, 2)],
        t.y,
        r[(2, 0)],
        r[(2, 1)],
        r[(2, 2)],
        t.z,
        0.0,
        0.0,
        0.0,
        1.0,
    ]);
}

fn array<'py>(
    py: Python<'py>,
    data: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    numpy::PyArray1::from_vec(py, data).reshape(shape.to_vec())
}

/// `ik`'s answer: the solutions and which of them exist.
type Solutions<'py> = (Bound<'py, PyArrayDyn<f64>>, Bound<'py, PyArrayDyn<bool>>);

/// `frame ← base` for the frames of the CLI's `--frame`: `base` (the controller's: `None`,
/// nothing to convert), `base_link` (ROS's, `Rz(π)·base`) and `table` (`Rz(π/4)ᵀ·base_link`).
fn frame_from_base(frame: &str) -> PyResult<Option<nalgebra::Matrix4<f64>>> {
    use urdraw_kin::frame::{base_link_from_base, table_from_base};
    Ok(match frame {
        "base" => None,
        "base_link" => Some(base_link_from_base().to_matrix()),
        "table" => Some(table_from_base().to_matrix()),
        other => {
            return Err(value_error(format!(
                "frame: `{other}` is not base, base_link or table"
            )));
        }
    })
}

/// A UR arm: D-H model, joint limits and a TCP.
#[pyclass(module = "urdraw", frozen)]
struct Model {
    model: DhModel,
    tool0_from_tcp: Pose<Tool0, Tcp>,
}

impl Model {
    /// IK of `poses[rows]` in [`CHUNK`]s (`hints` one per pose, one for all, or none), each
    /// pose's solutions handed to `each` with its row.
    fn solve_rows(
        &self,
        poses: &[Pose<Base, Tcp>],
        hints: &[JointVector],
        rows: std::ops::Range<usize>,
        mut each: impl FnMut(usize, &ik::IkSolutions),
    ) {
        for chunk in chunks_of(rows) {
            let hints = hints_of(hints, chunk.clone());
            let solutions = ik_batch(
                &self.model,
                &self.tool0_from_tcp,
                &poses[chunk.clone()],
                hints,
            );
            for (i, solutions) in chunk.zip(&solutions) {
                each(i, solutions);
            }
        }
    }
}

#[pymethods]
impl Model {
    /// `Model("ur5")` (any built-in model: ur3, ur3e, ur5, ur5e, ur10, ur10e, ur16e, …), or
    /// `Model(file="arm.toml")` (a urdraw model file), with an optional `tcp` (a 4×4 tool0 →
    /// TCP matrix; default: the model file's `[tcp]`, or tool0).
    #[new]
    #[pyo3(signature = (name = "ur5", *, file = None, tcp = None))]
    fn new(
        py: Python<'_>,
        name: &str,
        file: Option<std::path::PathBuf>,
        tcp: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (model, file_tcp) = match file {
            Some(path) => {
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    value_error(format!("file: cannot read {}: {e}", path.display()))
                })?;
                DhModel::from_toml_str(&text, &path.display().to_string())
                    .map_err(|e| value_error(format!("file: {e}")))?
            }
            None => (
                DhModel::ur(
                    name.parse::<UrModel>()
                        .map_err(|e| value_error(format!("name: {e}")))?,
                ),
                None,
            ),
        };
        let tool0_from_tcp = match tcp {
            Some(t) => {
                let a = floats(py, t, "tcp")?;
                let (data, _, batched) = matrices(&a, "tcp")?;
                if batched {
                    return Err(value_error("tcp: expected one (4, 4) matrix"));
                }
                let m = nalgebra::Matrix4::from_row_slice(data);
                Pose::try_from_matrix(&m, POSE_TOLERANCE)
                    .map_err(|e| value_error(format!("tcp: {e}")))?
            }
            None => file_tcp.unwrap_or_else(Pose::identity),
        };
        Ok(Self {
            model,
            tool0_from_tcp,
        })
    }

    /// `Model.from_dh(a, d, alpha, theta_offset=None, name="custom")`: a model from D-H arrays
    /// (m, rad), with the UR family's joint limits.
    #[staticmethod]
    #[pyo3(signature = (a, d, alpha, theta_offset = None, name = "custom"))]
    fn from_dh(
        py: Python<'_>,
        a: &Bound<'_, PyAny>,
        d: &Bound<'_, PyAny>,
        alpha: &Bound<'_, PyAny>,
        theta_offset: Option<&Bound<'_, PyAny>>,
        name: &str,
    ) -> PyResult<Self> {
        let six = |x: &Bound<'_, PyAny>, what: &str| six(py, x, what);
        let offsets = match theta_offset {
            Some(t) => six(t, "theta_offset")?,
            None => [0.0; 6],
        };
        let limits = *DhModel::ur5().limits();
        let model = DhModel::new(
            name,
            six(a, "a")?,
            six(d, "d")?,
            six(alpha, "alpha")?,
            offsets,
            limits,
        )
        .map_err(|e| value_error(e.to_string()))?;
        Ok(Self {
            model,
            tool0_from_tcp: Pose::identity(),
        })
    }

    /// The model's name.
    #[getter]
    fn name(&self) -> String {
        self.model.name().to_string()
    }

    /// The TCP in tool0, a 4×4 matrix.
    #[getter]
    fn tcp<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let mut out = vec![0.0; 16];
        write_matrix(&mut out, &self.tool0_from_tcp.to_matrix());
        array(py, out, &[4, 4])
    }

    /// `fk(q, frame="base")`: the TCP pose in `frame` (`base`, `base_link` or `table`) for
    /// joints `q` (rad), `(6,)` → `(4, 4)` or `(N, 6)` → `(N, 4, 4)`.
    #[pyo3(signature = (q, frame = "base"))]
    fn fk<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: &str,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let frame_from_base = frame_from_base(frame)?;
        let q = floats(py, q, "q")?;
        let (data, n, batched) = rows(&q, 6, "q")?;
        let out = py.allow_threads(|| {
            // Each pose written in place, row-major, straight from its rotation and
            // translation (a 4×4 matrix built and pushed entry by entry cost a sixth more).
            let mut out = vec![0.0; 16 * n];
            let mut q = Vec::with_capacity(CHUNK);
            for (chunk, cells) in chunks_of(0..n).zip(out.chunks_mut(16 * CHUNK)) {
                joints_into(&mut q, data, chunk);
                let poses = fk_batch(&self.model, &self.tool0_from_tcp, &q);
                for (base_from_tcp, cell) in poses.iter().zip(cells.chunks_exact_mut(16)) {
                    match &frame_from_base {
                        None => write_pose(cell, base_from_tcp),
                        Some(f) => write_matrix(cell, &(f * base_from_tcp.to_matrix())),
                    }
                }
            }
            out
        });
        let shape = if batched { vec![n, 4, 4] } else { vec![4, 4] };
        array(py, out, &shape)
    }

    /// `ik(T, hint=None, frame="base")`: every solution for TCP poses `T` (`(4, 4)` or
    /// `(N, 4, 4)`, in `frame`): `(q, valid)` with `q` of shape `(N, 8, 6)` (rad, NaN where a
    /// branch has no solution) and `valid` `(N, 8)`; slot k holds branch `BRANCHES[k]`. `hint`
    /// (`(6,)` or `(N, 6)`) supplies the joints a singular pose does not determine.
    #[pyo3(signature = (t, hint = None, frame = "base"))]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        hint: Option<&Bound<'py, PyAny>>,
        frame: &str,
    ) -> PyResult<Solutions<'py>> {
        // A rotation about z: its inverse is its transpose.
        let into_base = frame_from_base(frame)?.map(|f| f.transpose());
        let t = floats(py, t, "T")?;
        let (data, n, batched) = matrices(&t, "T")?;
        let hint = hint.map(|h| floats(py, h, "hint")).transpose()?;
        let hints = match &hint {
            Some(h) => {
                let (hd, hn, hb) = rows(h, 6, "hint")?;
                if hb && hn != n {
                    return Err(value_error(format!("hint: {hn} rows for {n} poses")));
                }
                Some((hd, hb))
            }
            None => None,
        };
        let poses = (0..n)
            .map(|i| pose_of(data, i, "T", batched, into_base.as_ref()))
            .collect::<PyResult<Vec<_>>>()?;
        let (q, valid) = py.allow_threads(|| {
            // One hint per pose, one for all, or none (zeros): as `ik_batch` takes them.
            let hints: Vec<JointVector> = match hints {
                Some((hd, true)) => (0..n).map(|i| joints(hd, i)).collect(),
                Some((hd, false)) => vec![joints(hd, 0)],
                None => Vec::new(),
            };
            let mut q = vec![f64::NAN; n * 48];
            in_parts(n, &mut q, 48, &|rows, out| {
                let first = rows.start;
                self.solve_rows(&poses, &hints, rows, |i, solutions| {
                    for s in solutions {
                        let k = 48 * (i - first) + 6 * code(&s.branch);
                        out[k..k + 6].copy_from_slice(s.q.as_slice());
                    }
                });
            });
            // IK never gives NaN: a branch is there where its joints are numbers.
            let valid: Vec<bool> = q.chunks_exact(6).map(|s| !s[0].is_nan()).collect();
            (q, valid)
        });
        let (qs, vs): (&[usize], &[usize]) = if batched {
            (&[n, 8, 6], &[n, 8])
        } else {
            (&[8, 6], &[8])
        };
        let valid = numpy::PyArray1::from_vec(py, valid).reshape(vs.to_vec())?;
        Ok((array(py, q, qs)?, valid))
    }

    /// `ik_nearest(T, q_near, frame="base")`: the solution nearest `q_near` (2π-aware, within
    /// the joint limits) for each pose, `(6,)` (or `None`) for one pose, `(N, 6)` (NaN rows
    /// where none) for `N`.
    #[pyo3(signature = (t, q_near, frame = "base"))]
    fn ik_nearest<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        q_near: &Bound<'py, PyAny>,
        frame: &str,
    ) -> PyResult<Option<Bound<'py, PyArrayDyn<f64>>>> {
        // A rotation about z: its inverse is its transpose.
        let into_base = frame_from_base(frame)?.map(|f| f.transpose());
        let t = floats(py, t, "T")?;
        let (data, n, batched) = matrices(&t, "T")?;
        let near = floats(py, q_near, "q_near")?;
        let (nd, nn, nb) = rows(&near, 6, "q_near")?;
        if nb && nn != n {
            return Err(value_error(format!("q_near: {nn} rows for {n} poses")));
        }
        let poses = (0..n)
            .map(|i| pose_of(data, i, "T", batched, into_base.as_ref()))
            .collect::<PyResult<Vec<_>>>()?;
        let limits = self.model.limits();
        let near: Vec<JointVector> = (0..if nb { n } else { 1 }).map(|i| joints(nd, i)).collect();
        let nearest = |i: usize, solutions: &ik::IkSolutions| {
            let q0 = near[if nb { i } else { 0 }];
            solutions.nearest(&q0, limits).map(|(q, _)| q)
        };
        if !batched {
            let solutions = ik::ik_tcp(&self.model, &self.tool0_from_tcp, &poses[0], &near[0]);
            return match nearest(0, &solutions) {
                Some(q) => Ok(Some(array(py, q.as_slice().to_vec(), &[6])?)),
                None => Ok(None),
            };
        }
        let out = py.allow_threads(|| {
            let mut out = vec![f64::NAN; 6 * n];
            in_parts(n, &mut out, 6, &|rows, out| {
                let first = rows.start;
                self.solve_rows(&poses, &near, rows, |i, solutions| {
                    if let Some(q) = nearest(i, solutions) {
                        let k = 6 * (i - first);
                        out[k..k + 6].copy_from_slice(q.as_slice());
                    }
                });
            });
            out
        });
        Ok(Some(array(py, out, &[n, 6])?))
    }

    /// `jacobian(q, spatial=False)`: the body Jacobian of the TCP (twist in the TCP frame, v
    /// then ω), or with `spatial=True` the spatial one (in `base`): `(6, 6)` or `(N, 6, 6)`.
    #[pyo3(signature = (q, spatial = false))]
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        spatial: bool,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = floats(py, q, "q")?;
        let (data, n, batched) = rows(&q, 6, "q")?;
        let out = py.allow_threads(|| {
            let mut out = Vec::with_capacity(36 * n);
            let push = |out: &mut Vec<f64>, j: &nalgebra::Matrix6<f64>| {
                for r in 0..6 {
                    for c in 0..6 {
                        out.push(j[(r, c)]);
                    }
                }
            };
            let mut q = Vec::with_capacity(CHUNK);
            for chunk in chunks_of(0..n) {
                joints_into(&mut q, data, chunk);
                if spatial {
                    for q in &q {
                        push(&mut out, &spatial_jacobian(&self.model, q).0);
                    }
                } else {
                    for (_, jb) in jacobian_batch(&self.model, &self.tool0_from_tcp, &q) {
                        push(&mut out, &jb.0);
                    }
                }
            }
            out
        });
        let shape = if batched { vec![n, 6, 6] } else { vec![6, 6] };
        array(py, out, &shape)
    }

    /// `branch_of(q)`: the IK branch of joints `q` (`(6,)`), as `BRANCHES` names it.
    fn branch_of(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> PyResult<&'static str> {
        let q = floats(py, q, "q")?;
        let (data, _, batched) = rows(&q, 6, "q")?;
        if batched {
            return Err(value_error("q: expected shape (6,)"));
        }
        Ok(BRANCHES[code(&ik::branch_of(&self.model, &joints(data, 0)))])
    }

    fn __repr__(&self) -> String {
        format!("Model({:?})", self.model.name())
    }
}

#[pymodule]
fn _urdraw(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(drawing::draw_t, m)?)?;
    m.add_function(wrap_pyfunction!(drawing::draw, m)?)?;
    m.add_function(wrap_pyfunction!(drawing::paths, m)?)?;
    m.add("BRANCHES", BRANCHES.to_vec())?;
    Ok(())
}
