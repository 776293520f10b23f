//! Universal Robots kinematics for urdraw.
//!
//! # Overview
//!
//! - [`frame`]: frames as types. [`Pose<In, Of>`] is the placement of `Of` in `In`
//!   (`base_from_tool0: Pose<Base, Tool0>`), so that poses in different frames cannot be mixed.
//! - [`model`]: a robot is data, a [`DhModel`] (standard D-H table plus joint limits); the
//!   whole UR family is built in ([`UrModel`]), other tables load from TOML.
//! - [`fk`]: closed-form forward kinematics of the flange, any TCP, and every joint frame.
//! - [`jacobian`]: [`BodyJacobian`] `J_b` and [`SpatialJacobian`] `J_s` of any TCP, twists
//!   `[v; w]`, their determinant (closed form too), manipulability, smallest singular value.
//! - [`ik`]: every real IK solution (up to 8) with its branch, never NaN, and the selection of
//!   the nearest one within joint limits (2π-aware).
//! - [`se3`]: exp, log (accurate near 0 and π), adjoint, and the SPEC's `d_SO3`, `d_R3`.
//! - [`batch`]: [`fk_batch`], [`jacobian_batch`] and [`ik_batch`] over slices, several
//!   configurations per SIMD instruction (AVX-512, AVX2 or none, chosen at run time), bit for
//!   bit the single calls' results.
//!
//! Angles are radians and lengths metres everywhere.
//!
//! # Example
//!
//! ```
//! use urdraw_kin::{DhModel, JointVector, fk, ik, model::tool0_from_pen};
//!
//! let ur5 = DhModel::ur5();
//! let pen = tool0_from_pen();
//! let q = JointVector::from([2.7498, -1.0955, 1.6680, 0.9983, 1.5708, -1.9626]);
//! let base_from_pen = fk::base_from_tcp(&ur5, &pen, &q);
//! let solutions = ik::ik_tcp(&ur5, &pen, &base_from_pen, &q);
//! assert_eq!(solutions.len(), 8);
//! let (nearest, _branch) =
//!     ik::select_nearest(&solutions, &q, ur5.limits(), |_| true).ok_or("no solution")?;
//! assert!((nearest - q).norm() < 1e-9);
//! # Ok::<(), &'static str>(())
//! ```
//!
//! ## Optional cargo features
//!
//! - `toml` (default): robot model files ([`DhModel::from_toml_str`]), with serde and toml.
//!   Without it the crate depends on nalgebra, thiserror and pulp (the batches' SIMD) only.
//!
//! ## Limitations
//!
//! - IK is closed-form for the UR layout only; other D-H tables are solved by refining the
//!   nearest UR layout's solutions with Newton's method (see [`ik`]).
//! - Joints are revolute and there are six of them.

pub mod batch;
pub mod fk;
pub mod frame;
pub mod ik;
pub mod jacobian;
mod lanes;
pub mod math;
pub mod model;
#[cfg(feature = "toml")]
mod model_file;
pub mod se3;

pub use batch::{
    body_points_batch, det_body_jacobian_batch, fk_batch, ik_batch, jacobian_batch,
    jacobian_lu_batch,
};
pub use frame::{Base, BaseLink, Board, Frame, Point, Pose, Table, Tcp, Tool0};
pub use jacobian::{BodyJacobian, Lu6, SpatialJacobian};
pub use math::{JointVector, Mat3, Mat6, Vec3};

pub use model::{DhModel, JointLimits, Structure, UrModel};
/// The linear algebra this crate's API is written in (nalgebra 0.34), so that a user needs no
/// second copy to name `IsometryMatrix3`, `Rotation3` or `Vector6`.
pub use nalgebra;
pub use nalgebra::{IsometryMatrix3, Matrix4, Rotation3, UnitQuaternion, Vector3, Vector6};

/// Errors of this crate. Messages carry the offending values.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KinError {
    /// A model name that is not built in.
    #[error(
        "unknown robot model `{name}` (built in: ur3, ur3e, ur5, ur5e, ur7e, ur8long, ur10, ur10e, ur12e, ur15, ur16e, ur18, ur20, ur30)"
    )]
    UnknownModel {
        /// The name given.
        name: String,
    },
    /// A D-H table or limit set that is not usable.
    #[error("invalid model `{model}`: {message}")]
    InvalidModel {
        /// The model's name.
        model: String,
        /// What is wrong, with the values.
        message: String,
    },
    /// A model file that does not parse or validate.
    #[error("{file}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    ModelFile {
        /// The file's name.
        file: String,
        /// The line of the offending key, 1-based, where known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A NaN or infinity where a number was needed.
    #[error("{what} contains a non-finite value {value}")]
    NonFinite {
        /// What held it.
        what: String,
        /// The value.
        value: f64,
    },
    /// A 4×4 matrix that is not a rigid transform.
    #[error(
        "not a rigid transform: |RᵀR − I| = {orthonormality_error:.3e}, det R = {determinant:.6}, last row off by {last_row_error:.3e}"
    )]
    NotAPose {
        /// Frobenius norm of `RᵀR − I`.
        orthonormality_error: f64,
        /// Largest deviation of the last row from `[0 0 0 1]`.
        last_row_error: f64,
        /// Determinant of the rotation block.
        determinant: f64,
    },
}
