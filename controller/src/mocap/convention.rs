//! The motion-capture system's frame convention, applied once on receipt: which of its axes
//! give 𝒩's n1, n2, n3 (a signed permutation: z-up systems map x, y, z; y-up ones, e.g.
//! x, −z, y), its length unit, and a fixed rotation from the vehicle's body frame to the frame
//! the tracker fits to the markers (the paper's Tracker-frame error is such an offset).

use crate::math::{Mat3, Quat, Vec3};

/// One of 𝒩's axes as a mocap axis with a sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignedAxis {
    /// 0 = x, 1 = y, 2 = z of the mocap frame.
    pub axis: usize,
    /// +1 or −1.
    pub sign: i8,
}

impl std::str::FromStr for SignedAxis {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (sign, name) = match text.strip_prefix('-') {
            Some(rest) => (-1, rest),
            None => (1, text.strip_prefix('+').unwrap_or(text)),
        };
        let axis = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return Err(format!("{text:?} is not one of x, y, z, -x, -y, -z")),
        };
        Ok(Self { axis, sign })
    }
}

/// Why a frame convention was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConventionError {
    /// The axes do not name x, y and z once each.
    #[error("`axes` must name x, y and z once each, each with a sign")]
    AxesNotAPermutation,
    /// The axes map a right-handed frame onto a left-handed one.
    #[error("`axes` are a mirror (a left-handed frame): flip the sign of one axis")]
    Mirror,
    /// The length unit.
    #[error(transparent)]
    Unit(#[from] crate::validate::FieldError),
}

/// How mocap poses map into 𝒩 and the vehicle's body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameConvention {
    /// The mocap axes that give n1, n2, n3.
    pub axes: [SignedAxis; 3],
    /// Metres per mocap length unit (1 for m, 0.001 for mm).
    pub metres_per_unit: f64,
    /// Rotation from the vehicle's body frame to the tracked body frame.
    pub body_offset: Quat,
}

impl Default for FrameConvention {
    /// z up, metres, no offset: the frame VRPN servers commonly publish.
    fn default() -> Self {
        Self {
            axes: [
                SignedAxis { axis: 0, sign: 1 },
                SignedAxis { axis: 1, sign: 1 },
                SignedAxis { axis: 2, sign: 1 },
            ],
            metres_per_unit: 1.0,
            body_offset: Quat::identity(),
        }
    }
}

impl FrameConvention {
    /// The rotation from the mocap frame to 𝒩.
    #[must_use]
    pub fn rotation(&self) -> Mat3 {
        let mut r = Mat3::zeros();
        for (row, a) in self.axes.iter().enumerate() {
            r[(row, a.axis)] = f64::from(a.sign);
        }
        r
    }

    /// Checks that the axes are a rotation (each mocap axis once, right-handed) and the unit
    /// is finite and positive.
    ///
    /// # Errors
    /// What is wrong, naming the field.
    pub fn validate(&self) -> Result<(), ConventionError> {
        let mut used = [false; 3];
        for a in &self.axes {
            if a.axis > 2 || used[a.axis] || !(a.sign == 1 || a.sign == -1) {
                return Err(ConventionError::AxesNotAPermutation);
            }
            used[a.axis] = true;
        }
        if self.rotation().determinant() < 0.0 {
            return Err(ConventionError::Mirror);
        }
        crate::validate::check_bound(
            "metres_per_unit",
            self.metres_per_unit,
            crate::validate::Bound::Above(0.0),
        )?;
        Ok(())
    }

    /// A pose in the mocap frame (position in its unit, `q` its body-to-mocap quaternion) in
    /// 𝒩 and the vehicle's body frame. The tracked body's own axes follow the mocap frame's
    /// convention (a y-up system's rigid body is y-up too), so they are mapped the same way:
    /// `q_NB = q_R · q · q_R⁻¹ · q_offset`, with `q_R` the rotation from the mocap frame to 𝒩.
    #[must_use]
    pub fn apply(&self, position: &Vec3, q: &Quat) -> (Vec3, Quat) {
        let r = self.rotation();
        let to_n = Quat::from_matrix(&r);
        (
            r * position * self.metres_per_unit,
            to_n * q * to_n.inverse() * self.body_offset,
        )
    }
}
