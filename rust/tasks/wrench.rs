//! The TCP wrench of one arm from its contact sensors (step 4 of the parent module's tick).

use super::arrays::Row;

/// The TCP-wrench inputs of one arm.
#[derive(Debug, Clone)]
pub(super) struct WrenchArm {
    pub(super) tcp_site: usize,
    pub(super) base_body: usize,
    pub(super) sensors: Vec<usize>,
}

/// Size of one contact sensor's output: found, force 3, torque 3, centroid 3.
pub(super) const CONTACT_SENSOR_DIM: usize = 10;

/// Whether a rotation matrix is the identity (as numpy's `allclose` with `atol=1e-12` sees it):
/// a base that is not turned needs no rotation of the wrench.
fn is_identity(r: &[f64; 9]) -> bool {
    r.iter().enumerate().all(|(j, &x)| {
        let want = if j % 4 == 0 { 1.0 } else { 0.0 };
        (x - want).abs() <= 1e-12 + 1e-5 * want
    })
}

pub(super) fn tcp_wrench(row: &Row, arm: &WrenchArm, out: &mut [f64]) {
    let [px, py, pz] = row.site(arm.tcp_site);
    let mut w = [0.0; 6];
    let mut found = false;
    for &adr in &arm.sensors {
        let s = &row.sensordata[adr..adr + CONTACT_SENSOR_DIM];
        if s[0] == 0.0 {
            continue;
        }
        found = true;
        // The sensor reports what the gripper exerts on the rest, at the force centroid:
        // negate for the reaction and move the torque to the TCP.
        let (fx, fy, fz) = (-s[1], -s[2], -s[3]);
        let (rx, ry, rz) = (s[7] - px, s[8] - py, s[9] - pz);
        w[0] += fx;
        w[1] += fy;
        w[2] += fz;
        w[3] += -s[4] + ry * fz - rz * fy;
        w[4] += -s[5] + rz * fx - rx * fz;
        w[5] += -s[6] + rx * fy - ry * fx;
    }
    let r = row.body_mat(arm.base_body);
    if found && !is_identity(&r) {
        // World to base frame: each 3-vector v becomes R^T v.
        for half in 0..2 {
            let v = [w[3 * half], w[3 * half + 1], w[3 * half + 2]];
            for j in 0..3 {
                out[3 * half + j] = v[0] * r[j] + v[1] * r[3 + j] + v[2] * r[6 + j];
            }
        }
    } else {
        out.copy_from_slice(&w);
    }
}
