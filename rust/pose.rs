//! The 7-D end-effector pose and its conventions.
//!
//! A pose is `[x, y, z, roll, pitch, yaw, gripper_width]` (metres, radians, metres), expressed in
//! the arm's base frame.
//!
//! * **Orientation** uses URDF roll-pitch-yaw, i.e. extrinsic X-Y-Z rotations about the fixed
//!   base axes: `R = Rz(yaw) * Ry(pitch) * Rx(roll)`.
//! * **Extraction** ([`rotation_to_rpy`]) returns pitch in `[-pi/2, pi/2]` and roll, yaw wrapped
//!   to `(-pi, pi]`. At gimbal lock (`|pitch| = pi/2`) roll is set to 0 and the whole rotation
//!   about the vertical is put into yaw.
//! * **Mismatch** ([`mismatch`]) between a command `c` and an execution `e` is
//!   `[p_c - p_e, log(R_c * R_e^T), w_c - w_e]`: the position difference in the base frame, the
//!   rotation vector (axis times angle, angle in `[0, pi]`, axis in the base frame) of the rotation
//!   that takes the executed orientation to the commanded one, and the gripper-width difference.
//! * **Relative command** ([`apply_delta`]) of a delta `d` to a pose `p`:
//!   `[p_p + d_xyz (base frame), R_p * exp(d_rot) (rotation vector in the tool frame), w_p + d_w]`,
//!   the orientation re-extracted as above. A delta of zeros returns the pose with its angles in
//!   the extraction's ranges. [`delta_between`] is its inverse: the delta that takes `p` to `q`,
//!   `[p_q - p_p, log(R_p^T * R_q) (tool frame), w_q - w_p]`.

use nalgebra::{Isometry3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// Index of the gripper width in a 7-D pose.
pub const GRIPPER: usize = 6;

/// Names of the 7 pose components, for error messages.
pub const COMPONENT_NAMES: [&str; 7] = ["x", "y", "z", "roll", "pitch", "yaw", "gripper"];

/// Wraps an angle to `(-pi, pi]`. Non-finite input gives NaN.
pub fn wrap_angle(x: f64) -> f64 {
    if !x.is_finite() {
        return f64::NAN;
    }
    if x > -PI && x <= PI {
        return x;
    }
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    // rem_euclid gives [0, 2pi), so y is in [-pi, pi); move -pi to +pi.
    if y <= -PI {
        y + 2.0 * PI
    } else {
        y
    }
}

/// Rotation `Rz(yaw) * Ry(pitch) * Rx(roll)` as a unit quaternion.
pub fn rpy_to_quat(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    let (sr, cr) = (0.5 * roll).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    let (sy, cy) = (0.5 * yaw).sin_cos();
    // q = qz(yaw) * qy(pitch) * qx(roll)
    let w = cy * cp * cr + sy * sp * sr;
    let x = cy * cp * sr - sy * sp * cr;
    let y = cy * sp * cr + sy * cp * sr;
    let z = sy * cp * cr - cy * sp * sr;
    UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z))
}

/// Roll, pitch, yaw of a rotation matrix (see the module docs for the ranges).
pub fn rotation_to_rpy(r: &Rotation3<f64>) -> [f64; 3] {
    let m = r.matrix();
    let r00 = m[(0, 0)];
    let r10 = m[(1, 0)];
    let r20 = m[(2, 0)].clamp(-1.0, 1.0);
    let cp = r00.hypot(r10);
    let pitch = (-r20).atan2(cp);
    if cp > 1e-10 {
        let roll = m[(2, 1)].atan2(m[(2, 2)]);
        let yaw = r10.atan2(r00);
        [wrap_angle(roll), pitch, wrap_angle(yaw)]
    } else {
        // Gimbal lock: only roll - yaw (pitch = +pi/2) or roll + yaw (pitch = -pi/2) is defined.
        let yaw = (-m[(0, 1)]).atan2(m[(1, 1)]);
        [0.0, pitch, wrap_angle(yaw)]
    }
}

/// Roll, pitch, yaw of a unit quaternion.
pub fn quat_to_rpy(q: &UnitQuaternion<f64>) -> [f64; 3] {
    rotation_to_rpy(&q.to_rotation_matrix())
}

/// Rotation vector (axis times angle, angle in `[0, pi]`) of a unit quaternion, computed with
/// `atan2` so that it stays accurate for tiny angles.
pub fn quat_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (w, v) = if q.w >= 0.0 {
        (q.w, q.vector().into_owned())
    } else {
        (-q.w, -q.vector().into_owned())
    };
    let s = v.norm();
    if s < 1e-12 {
        // angle = 2 atan2(s, w) ~ 2 s / w
        v * (2.0 / w.max(1e-300))
    } else {
        v * (2.0 * s.atan2(w) / s)
    }
}

/// Rigid transform of the position and orientation part `[x, y, z, roll, pitch, yaw]`.
pub fn pose6_to_isometry(p: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        rpy_to_quat(p[3], p[4], p[5]),
    )
}

/// `[x, y, z, roll, pitch, yaw]` of a rigid transform.
pub fn isometry_to_pose6(t: &Isometry3<f64>) -> [f64; 6] {
    let rpy = quat_to_rpy(&t.rotation);
    let p = t.translation.vector;
    [p.x, p.y, p.z, rpy[0], rpy[1], rpy[2]]
}

/// The mismatch `c ⊖ e` between a commanded and an executed 7-D pose (see the module docs):
/// `[p_c - p_e (base frame), rotation vector of R_c * R_e^T (base frame), w_c - w_e]`.
///
/// Pure arithmetic: it cannot fail, and non-finite input propagates as NaN. Callers that take
/// user data check finiteness first.
pub fn mismatch(c: &[f64; 7], e: &[f64; 7]) -> [f64; 7] {
    let qc = rpy_to_quat(c[3], c[4], c[5]);
    let qe = rpy_to_quat(e[3], e[4], e[5]);
    let rv = quat_log(&(qc * qe.inverse()));
    [
        c[0] - e[0],
        c[1] - e[1],
        c[2] - e[2],
        rv.x,
        rv.y,
        rv.z,
        c[GRIPPER] - e[GRIPPER],
    ]
}

/// The pose `p` moved by the relative command `d` (see the module docs): translation in the base
/// frame, rotation vector `d[3..6]` in the tool frame (right-multiplied), gripper width added.
///
/// Pure arithmetic like [`mismatch`]: callers that take user data check finiteness first.
pub fn apply_delta(p: &[f64; 7], d: &[f64; 7]) -> [f64; 7] {
    let r = rpy_to_quat(p[3], p[4], p[5]);
    let turn = UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5]));
    let rpy = quat_to_rpy(&(r * turn));
    [
        p[0] + d[0],
        p[1] + d[1],
        p[2] + d[2],
        rpy[0],
        rpy[1],
        rpy[2],
        p[GRIPPER] + d[GRIPPER],
    ]
}

/// The relative command that takes `p` to `q`: the inverse of [`apply_delta`],
/// `apply_delta(p, delta_between(p, q)) == q` up to the angles' extraction ranges.
///
/// Pure arithmetic like [`mismatch`].
pub fn delta_between(p: &[f64; 7], q: &[f64; 7]) -> [f64; 7] {
    let rp = rpy_to_quat(p[3], p[4], p[5]);
    let rq = rpy_to_quat(q[3], q[4], q[5]);
    let rv = quat_log(&(rp.inverse() * rq));
    [
        q[0] - p[0],
        q[1] - p[1],
        q[2] - p[2],
        rv.x,
        rv.y,
        rv.z,
        q[GRIPPER] - p[GRIPPER],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn delta_turns_in_the_tool_frame_and_inverts_mismatch() {
        let p = [0.3, -0.1, 0.2, 0.2, -0.4, 1.0, 0.03];
        let d = [0.01, -0.02, 0.005, 0.05, -0.03, 0.02, -0.004];
        let q = apply_delta(&p, &d);
        for i in [0, 1, 2, GRIPPER] {
            assert!((q[i] - p[i] - d[i]).abs() < 1e-15);
        }
        // The turn is about the tool's axes: R_q = R_p * exp(d_rot).
        let rp = rpy_to_quat(p[3], p[4], p[5]);
        let rq = rpy_to_quat(q[3], q[4], q[5]);
        let local = quat_log(&(rp.inverse() * rq));
        assert!((local - Vector3::new(d[3], d[4], d[5])).norm() < 1e-12);
        // The mismatch of the moved pose against the original is the turn seen in the base frame.
        let m = mismatch(&q, &p);
        let base = rp * Vector3::new(d[3], d[4], d[5]);
        assert!((Vector3::new(m[3], m[4], m[5]) - base).norm() < 1e-12);
        let back = delta_between(&p, &q);
        assert!(back
            .iter()
            .zip(d.iter())
            .all(|(a, b)| (a - b).abs() < 1e-12));
        let z = apply_delta(&p, &[0.0; 7]);
        assert!(z.iter().zip(p.iter()).all(|(a, b)| (a - b).abs() < 1e-12));
    }

    fn rx(a: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::x_axis(), a)
    }
    fn ry(a: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::y_axis(), a)
    }
    fn rz(a: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), a)
    }

    #[test]
    fn wrap_angle_range() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
        assert!((wrap_angle(-2.0 * PI - 0.1) + 0.1).abs() < 1e-12);
        assert_eq!(wrap_angle(0.3), 0.3);
        assert!(wrap_angle(f64::NAN).is_nan());
        assert!(wrap_angle(f64::INFINITY).is_nan());
        for k in -50..50 {
            let x = 0.37 * k as f64;
            let w = wrap_angle(x);
            assert!(w > -PI && w <= PI);
            assert!(
                ((x - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((x - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
    }

    #[test]
    fn rpy_matches_extrinsic_xyz() {
        let (r, p, y) = (0.3, -0.7, 2.1);
        let expected = rz(y) * ry(p) * rx(r);
        let q = rpy_to_quat(r, p, y);
        assert!((q.to_rotation_matrix().matrix() - expected.matrix()).norm() < 1e-12);
        let rpy = rotation_to_rpy(&expected);
        assert!(
            (rpy[0] - r).abs() < 1e-12 && (rpy[1] - p).abs() < 1e-12 && (rpy[2] - y).abs() < 1e-12
        );
    }

    #[test]
    fn rpy_round_trip_and_ranges() {
        let mut k = 0.0_f64;
        for _ in 0..1000 {
            k += 1.0;
            let r = (k * 0.731).sin() * 4.0;
            let p = (k * 0.377).cos() * 3.0;
            let y = (k * 1.13).sin() * 5.0;
            let q = rpy_to_quat(r, p, y);
            let rpy = quat_to_rpy(&q);
            assert!(rpy[0] > -PI && rpy[0] <= PI);
            assert!(rpy[2] > -PI && rpy[2] <= PI);
            assert!(rpy[1].abs() <= PI / 2.0);
            let q2 = rpy_to_quat(rpy[0], rpy[1], rpy[2]);
            assert!(q.angle_to(&q2) < 1e-9);
        }
        // gimbal lock
        let q = rpy_to_quat(0.4, PI / 2.0, 1.0);
        let rpy = quat_to_rpy(&q);
        assert!(q.angle_to(&rpy_to_quat(rpy[0], rpy[1], rpy[2])) < 1e-7);
        let q = rpy_to_quat(0.4, -PI / 2.0, 1.0);
        let rpy = quat_to_rpy(&q);
        assert!(q.angle_to(&rpy_to_quat(rpy[0], rpy[1], rpy[2])) < 1e-7);
    }

    #[test]
    fn quat_log_small_and_large() {
        let axis = Vector3::new(1.0, -2.0, 0.5).normalize();
        for &a in &[0.0, 1e-10, 1e-6, 0.1, 1.0, 3.0, PI - 1e-9] {
            let q = UnitQuaternion::from_scaled_axis(axis * a);
            let v = quat_log(&q);
            assert!(
                (v - axis * a).norm() < 1e-12 * (1.0 + a),
                "angle {a}: {v:?}"
            );
        }
        // double cover: -q gives the same rotation vector
        let q = UnitQuaternion::from_scaled_axis(axis * 0.5);
        let nq = UnitQuaternion::new_unchecked(-q.into_inner());
        assert!((quat_log(&nq) - axis * 0.5).norm() < 1e-12);
    }

    #[test]
    fn mismatch_conventions() {
        let e = [0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0.02];
        let m = mismatch(&e, &e);
        assert!(m.iter().all(|v| v.abs() < 1e-12));
        // command = execution rotated by 0.1 rad about base z: mismatch rotation = (0, 0, 0.1)
        let qe = rpy_to_quat(e[3], e[4], e[5]);
        let qc = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1) * qe;
        let rpy = quat_to_rpy(&qc);
        let c = [0.15, 0.2, 0.25, rpy[0], rpy[1], rpy[2], 0.03];
        let m = mismatch(&c, &e);
        let expected = [0.05, 0.0, -0.05, 0.0, 0.0, 0.1, 0.01];
        for i in 0..7 {
            assert!((m[i] - expected[i]).abs() < 1e-12, "{m:?}");
        }
    }

    #[test]
    fn pose6_isometry_round_trip() {
        let p = [0.3, -0.1, 0.2, 0.5, -0.4, 2.5];
        let t = pose6_to_isometry(&p);
        let p2 = isometry_to_pose6(&t);
        for i in 0..6 {
            assert!((p[i] - p2[i]).abs() < 1e-12);
        }
    }
}
