//! Frames as types: a [`Pose<In, Of>`] is the placement of frame `Of` expressed in frame `In`
//! (the SPEC's `T_in_of`, Pinocchio's `inMof`), and a [`Point<In>`] is a point in frame `In`.
//!
//! Compositions read right to left and only type-check when the inner frames agree:
//! `Pose<A, B> * Pose<B, C> -> Pose<A, C>`, `Pose<A, B> * Point<B> -> Point<A>`. Variables
//! are named `a_from_b` (`base_from_tool0`), points `p_in_a` (`p_in_table`).
//!
//! The frames (SPEC §1):
//!
//! | marker | frame |
//! | --- | --- |
//! | [`Base`] | the UR controller's base frame, the frame of the D-H model (what the pendant shows) |
//! | [`BaseLink`] | ROS's `base_link`: `base` turned by π about z |
//! | [`Table`] | `base_link` turned by +π/4 about z, aligned with the table edges (the safety box) |
//! | [`Tool0`] | the flange, the end of the D-H chain |
//! | [`Tcp`] | the tool centre point, rigidly attached to `tool0`; the pen tip in drawing tasks |
//! | [`Board`] | a drawing board: origin on the board, z along the board normal |

use std::fmt;
use std::marker::PhantomData;
use std::ops::Mul;

use nalgebra::{IsometryMatrix3, Matrix4, Rotation3, Translation3};

use crate::math::{Mat3, Vec3};

/// A coordinate frame marker.
pub trait Frame: Copy + Default + fmt::Debug + 'static {
    /// The frame's name as the SPEC and the CLI spell it.
    const NAME: &'static str;
}

macro_rules! frames {
    ($($(#[$doc:meta])* $ty:ident = $name:literal;)*) => {$(
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct $ty;
        impl Frame for $ty {
            const NAME: &'static str = $name;
        }
    )*};
}

frames! {
    /// The UR controller's base frame (the D-H model's frame 0).
    Base = "base";
    /// ROS's `base_link` frame: `base` turned by π about z (x and y flipped).
    BaseLink = "base_link";
    /// The table frame: `base_link` turned by +π/4 about z. The safety box is given in it.
    Table = "table";
    /// The flange frame at the end of the D-H chain.
    Tool0 = "tool0";
    /// The tool centre point (the pen tip when drawing), rigidly attached to `tool0`.
    Tcp = "tcp";
    /// A drawing board: origin on the board, x and y in its plane, z along its normal.
    Board = "board";
}

/// The placement of frame `Of` expressed in frame `In`: maps coordinates in `Of` to coordinates
/// in `In`. Rotation matrix plus translation (metres).
pub struct Pose<In, Of> {
    iso: IsometryMatrix3<f64>,
    frames: PhantomData<(In, Of)>,
}

impl<In, Of> Clone for Pose<In, Of> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<In, Of> Copy for Pose<In, Of> {}

impl<In: Frame, Of: Frame> fmt::Debug for Pose<In, Of> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Pose<{}, {}>({:?})", In::NAME, Of::NAME, self.iso)
    }
}

impl<In, Of> PartialEq for Pose<In, Of> {
    fn eq(&self, other: &Self) -> bool {
        self.iso == other.iso
    }
}

impl<In, Of> Pose<In, Of> {
    /// The identity placement.
    pub fn identity() -> Self {
        Self::from_isometry(IsometryMatrix3::identity())
    }

    /// A pose from a rotation and a translation (metres) of `Of`'s origin in `In`.
    pub fn from_parts(translation_m: Vec3, rotation: Rotation3<f64>) -> Self {
        Self::from_isometry(IsometryMatrix3::from_parts(
            Translation3::from(translation_m),
            rotation,
        ))
    }

    /// Wraps an untyped isometry: the caller asserts which frames it relates.
    pub fn from_isometry(iso: IsometryMatrix3<f64>) -> Self {
        Self {
            iso,
            frames: PhantomData,
        }
    }

    /// The untyped isometry.
    pub fn isometry(&self) -> &IsometryMatrix3<f64> {
        &self.iso
    }

    /// The rotation taking `Of` axes to `In` axes.
    pub fn rotation(&self) -> &Rotation3<f64> {
        &self.iso.rotation
    }

    /// The rotation as a matrix whose columns are `Of`'s axes in `In`.
    pub fn rotation_matrix(&self) -> &Mat3 {
        self.iso.rotation.matrix()
    }

    /// The origin of `Of` in `In` coordinates, metres.
    pub fn translation(&self) -> Vec3 {
        self.iso.translation.vector
    }

    /// The origin of `Of` as a point in `In`.
    pub fn origin(&self) -> Point<In> {
        Point::new(self.iso.translation.vector)
    }

    /// The homogeneous 4×4 matrix.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        self.iso.to_homogeneous()
    }

    /// The inverse placement: `Of` from `In`.
    pub fn inverse(&self) -> Pose<Of, In> {
        Pose::from_isometry(self.iso.inverse())
    }

    /// Builds a pose from a homogeneous matrix, checking that its last row is `[0 0 0 1]` and
    /// that its rotation block is orthonormal with determinant +1 within `tolerance`
    /// (Frobenius norm of `RᵀR − I`). The rotation is re-orthonormalised.
    pub fn try_from_matrix(m: &Matrix4<f64>, tolerance: f64) -> Result<Self, crate::KinError> {
        if let Some(value) = m.iter().find(|v| !v.is_finite()) {
            return Err(crate::KinError::NonFinite {
                what: "pose matrix".into(),
                value: *value,
            });
        }
        let last_row_error =
            (m[(3, 0)].abs() + m[(3, 1)].abs() + m[(3, 2)].abs()).max((m[(3, 3)] - 1.0).abs());
        let r: Mat3 = m.fixed_view::<3, 3>(0, 0).into_owned();
        let orthonormality_error = (r.transpose() * r - Mat3::identity()).norm();
        if last_row_error > tolerance || orthonormality_error > tolerance || r.determinant() <= 0.0
        {
            return Err(crate::KinError::NotAPose {
                orthonormality_error,
                last_row_error,
                determinant: r.determinant(),
            });
        }
        let rotation = Rotation3::from_matrix_eps(&r, 1e-15, 100, Rotation3::identity());
        Ok(Self::from_parts(
            m.fixed_view::<3, 1>(0, 3).into_owned(),
            rotation,
        ))
    }
}

impl<A, B, C> Mul<Pose<B, C>> for Pose<A, B> {
    type Output = Pose<A, C>;
    fn mul(self, rhs: Pose<B, C>) -> Pose<A, C> {
        Pose::from_isometry(self.iso * rhs.iso)
    }
}

impl<A, B, C> Mul<&Pose<B, C>> for &Pose<A, B> {
    type Output = Pose<A, C>;
    fn mul(self, rhs: &Pose<B, C>) -> Pose<A, C> {
        Pose::from_isometry(self.iso * rhs.iso)
    }
}

impl<A, B> Mul<Point<B>> for Pose<A, B> {
    type Output = Point<A>;
    fn mul(self, rhs: Point<B>) -> Point<A> {
        Point::new(self.iso.rotation * rhs.coords + self.iso.translation.vector)
    }
}

impl<A, B> Mul<&Point<B>> for &Pose<A, B> {
    type Output = Point<A>;
    fn mul(self, rhs: &Point<B>) -> Point<A> {
        Point::new(self.iso.rotation * rhs.coords + self.iso.translation.vector)
    }
}

/// `base_link = Rz(π)·base`: the ROS frame from the controller's frame (SPEC §1).
pub fn base_link_from_base() -> Pose<BaseLink, Base> {
    Pose::from_parts(Vec3::zeros(), rz(std::f64::consts::PI))
}

/// `p_table = Rz(π/4)ᵀ·p_base_link` (SPEC §1).
pub fn table_from_base_link() -> Pose<Table, BaseLink> {
    Pose::from_parts(Vec3::zeros(), rz(-std::f64::consts::FRAC_PI_4))
}

/// The table frame from the controller's base frame: `Rz(π/4)ᵀ·Rz(π)`.
pub fn table_from_base() -> Pose<Table, Base> {
    table_from_base_link() * base_link_from_base()
}

/// A rotation about z by `angle_rad`, with exact zeros (no `sin(π) = 1.2e-16` residue).
fn rz(angle_rad: f64) -> Rotation3<f64> {
    let (s, c) = if angle_rad == std::f64::consts::PI {
        (0.0, -1.0)
    } else {
        angle_rad.sin_cos()
    };
    Rotation3::from_matrix_unchecked(Mat3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0))
}

/// A point expressed in frame `In`, metres.
pub struct Point<In> {
    /// The coordinates in `In`, metres.
    pub coords: Vec3,
    frame: PhantomData<In>,
}

impl<In> Clone for Point<In> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<In> Copy for Point<In> {}

impl<In: Frame> fmt::Debug for Point<In> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Point<{}>({}, {}, {})",
            In::NAME,
            self.coords.x,
            self.coords.y,
            self.coords.z
        )
    }
}

impl<In> PartialEq for Point<In> {
    fn eq(&self, other: &Self) -> bool {
        self.coords == other.coords
    }
}

impl<In> Point<In> {
    /// A point from its coordinates in `In`, metres.
    pub fn new(coords: Vec3) -> Self {
        Self {
            coords,
            frame: PhantomData,
        }
    }
    /// A point from x, y, z in `In`, metres.
    pub fn xyz(x: f64, y: f64, z: f64) -> Self {
        Self::new(Vec3::new(x, y, z))
    }
    /// The distance to another point of the same frame, metres.
    pub fn distance_m(&self, other: &Self) -> f64 {
        (self.coords - other.coords).norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base_link_flips_x_and_y() {
        let p_in_base = Point::<Base>::xyz(0.3, -0.2, 0.1);
        let p_in_base_link = base_link_from_base() * p_in_base;
        assert_eq!(p_in_base_link.coords, Vec3::new(-0.3, 0.2, 0.1));
    }

    #[test]
    fn table_is_base_link_turned_by_quarter_pi() {
        // A point on base_link's +x axis is at angle -π/4 in the table frame.
        let p_in_base_link = Point::<BaseLink>::xyz(1.0, 0.0, 0.5);
        let p_in_table = table_from_base_link() * p_in_base_link;
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((p_in_table.coords - Vec3::new(h, -h, 0.5)).norm() < 1e-15);
        // base's +x axis is base_link's -x axis.
        let p_in_table = table_from_base() * Point::<Base>::xyz(1.0, 0.0, 0.0);
        assert!((p_in_table.coords - Vec3::new(-h, h, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn inverse_composes_to_identity() {
        let pose: Pose<Base, Tool0> = Pose::from_parts(
            Vec3::new(0.1, 0.2, 0.3),
            Rotation3::from_euler_angles(0.3, -0.2, 1.0),
        );
        let id: Pose<Base, Base> = pose * pose.inverse();
        assert!((id.to_matrix() - Matrix4::identity()).norm() < 1e-15);
    }

    #[test]
    fn try_from_matrix_rejects_non_rotations() {
        let mut m = Matrix4::identity();
        m[(0, 0)] = 2.0;
        assert!(Pose::<Base, Tool0>::try_from_matrix(&m, 1e-6).is_err());
        let mut m = Matrix4::identity();
        m[(3, 0)] = 1.0;
        assert!(Pose::<Base, Tool0>::try_from_matrix(&m, 1e-6).is_err());
        let m = Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0, 1.0, -1.0, 1.0));
        assert!(Pose::<Base, Tool0>::try_from_matrix(&m, 1e-6).is_err());
        assert!(Pose::<Base, Tool0>::try_from_matrix(&Matrix4::identity(), 1e-6).is_ok());
    }
}
