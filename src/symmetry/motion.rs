//! Proper rigid motions p ↦ R·p + t (rotation, no mirroring: a printed piece cannot be
//! turned into its mirror image, DESIGN.md "Parameters and tolerances").

use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidMotion {
    /// Columns of a proper rotation matrix (determinant +1).
    pub rotation: DMat3,
    pub translation: DVec3,
}

impl Default for RigidMotion {
    fn default() -> Self {
        RigidMotion::IDENTITY
    }
}

impl RigidMotion {
    pub const IDENTITY: RigidMotion = RigidMotion {
        rotation: DMat3::IDENTITY,
        translation: DVec3::ZERO,
    };

    /// The motion with rotation `rotation` that takes `from` to `to`.
    pub fn mapping_point(rotation: DMat3, from: DVec3, to: DVec3) -> RigidMotion {
        RigidMotion {
            rotation,
            translation: to - rotation * from,
        }
    }

    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    pub fn apply_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * v
    }

    pub fn inverse(&self) -> RigidMotion {
        let rt = self.rotation.transpose();
        RigidMotion {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn after(&self, other: &RigidMotion) -> RigidMotion {
        RigidMotion {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// Rotation angle in degrees (0 for the identity).
    pub fn angle_deg(&self) -> f64 {
        let r = &self.rotation;
        let trace = r.x_axis.x + r.y_axis.y + r.z_axis.z;
        ((trace - 1.0) * 0.5).clamp(-1.0, 1.0).acos().to_degrees()
    }

    /// Do the rotations agree within `tolerance` (largest entry difference)?
    pub fn same_rotation(&self, other: &RigidMotion, tolerance: f64) -> bool {
        let d = self.rotation - other.rotation;
        [d.x_axis, d.y_axis, d.z_axis]
            .iter()
            .all(|c| c.abs().max_element() <= tolerance)
    }
}

/// Right-handed orthonormal frame whose first axis is `u` and whose second lies in
/// the plane of `u` and `v` (Gram–Schmidt). `None` when they are (nearly) parallel.
pub fn frame(u: DVec3, v: DVec3) -> Option<DMat3> {
    let x = u.normalize_or_zero();
    let y = v - x * x.dot(v);
    if x == DVec3::ZERO || y.length() < 1e-6 * v.length().max(1e-300) {
        return None;
    }
    let y = y.normalize();
    Some(DMat3::from_cols(x, y, x.cross(y)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn inverse_and_composition() {
        let m = RigidMotion {
            rotation: DMat3::from_quat(DQuat::from_axis_angle(
                DVec3::new(1.0, 2.0, 3.0).normalize(),
                0.7,
            )),
            translation: DVec3::new(4.0, -1.0, 2.5),
        };
        let p = DVec3::new(0.3, 9.0, -2.0);
        assert!(m.inverse().apply(m.apply(p)).distance(p) < 1e-12);
        assert!(
            m.after(&m.inverse())
                .same_rotation(&RigidMotion::IDENTITY, 1e-12)
        );
        assert!((m.angle_deg() - 0.7f64.to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn frames_are_proper() {
        let f = frame(DVec3::new(1.0, 1.0, 0.0), DVec3::Z).unwrap();
        assert!((f.determinant() - 1.0).abs() < 1e-12);
        assert!(frame(DVec3::X, DVec3::X * 2.0).is_none());
    }
}
