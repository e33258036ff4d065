//! The task state as cameras see it: a per-episode calibration error per camera, which moves
//! everything that camera sees together, and a per-frame jitter per entry.
//!
//! # The declaration ([`View`])
//!
//! A task's config names its cameras (`view_cameras`, MuJoCo camera ids, at most
//! [`MAX_CAMERAS`], each once) and, per task-state entry, which of them sees it (`view_slots`,
//! an index into `view_cameras`) and what it is (`view_kinds`, the letter's character code):
//!
//! | letter | entries | what (world frame) |
//! |--------|---------|--------------------|
//! | `p` | 3 | a point: x, y, z (m) |
//! | `s` | 2 | a point on a surface: x, y (m); its height is the hooks' `surface_z` |
//! | `q` | 4 | an orientation: a unit quaternion w, x, y, z |
//! | `v` | 3 | a linear velocity (m/s) |
//! | `z` | 1 | an angle about the world z axis (rad) |
//! | `j` | 1 | a joint's angle between two parts seen together (rad) |
//! | `x` | 1 | known exactly (a fixture the experimenter placed, a count) |
//! | `h` | 3 | a gripper as this camera sees it: an arm's TCP x, y, z (m) |
//!
//! A kind of several entries comes as whole groups (`ppp`, `qqqq`), each seen by one camera.
//! The hand groups (`h`) come after the task's own entries (the hooks' `state_dim`): the view,
//! not the hooks, writes them, with the TCP site of arm `k` in the `k`-th hand group of each
//! camera. They are what lets an observer cancel a camera's calibration: an object and the
//! gripper seen by one camera are off by nearly the same shift near each other (a camera
//! policy reads the two side by side in one image; a task state without the hand would put
//! the object in the camera's frame and the gripper in the encoders').
//!
//! # The estimate (one environment, one tick)
//!
//! Camera `c` is at `o` with rotation `R` (MjData `cam_xpos`, `cam_xmat`: the columns of `R` are
//! the camera's axes in the world). Its episode's calibration error is `(dθ, dt)` in the camera
//! frame (`calibration[6c..6c+6]`: the camera believes it is turned by `dθ` and shifted by `dt`;
//! a hand-eye error for a camera on the arm, an extrinsic one for a camera on the base or the
//! world). With `ω = R dθ`, the same error as a rotation in the world frame:
//!
//! * `p`, `s`, `h`: `p + R dt + ω × (p − o)`: the small-angle form of `o + R dt + R exp(dθ) Rᵀ
//!   (p − o)`; at the few mrad of a calibration, the dropped term is `|dθ|² |p − o| / 2`,
//!   below 0.1 mm at a metre;
//! * `q`: `exp(ω) ⊗ q`, the exact rotation (a unit quaternion stays unit);
//! * `v`: `v + ω × v`, the time derivative of the point's estimate when the camera is at rest
//!   (the rotation error turns velocities; the translation cancels);
//! * `z`: `a + ω_z`;
//! * `j`: `a`: the rotation turns both parts alike, so their relative angle keeps it out;
//! * `x`: unchanged.
//!
//! Then every entry but the exact ones gets its jitter (`jitter[k]`, entry `k`'s value of the
//! tick's row of the caller's table). Quaternions are not renormalised after the jitter (the
//! task state's space is unbounded). Nothing allocates: the per-camera terms of a tick live in
//! a fixed array of [`MAX_CAMERAS`].

use super::{Config, Needs, Row};
use crate::error::{Error, Result};

/// The most cameras one task's view may name.
pub const MAX_CAMERAS: usize = 4;
/// Calibration values per camera: the rotation `dθ` (3, rad) then the translation `dt` (3, m).
pub const CALIBRATION_DIM: usize = 6;

/// What one task-state group is (see the module docs' table).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seen {
    Point,
    Surface,
    Quaternion,
    Velocity,
    Yaw,
    Joint,
    Exact,
    Hand,
}

impl Seen {
    fn from_code(code: f64) -> Option<Seen> {
        let letter = if code.fract() == 0.0 && (0.0..128.0).contains(&code) {
            code as u8 as char
        } else {
            return None;
        };
        Some(match letter {
            'p' => Seen::Point,
            's' => Seen::Surface,
            'q' => Seen::Quaternion,
            'v' => Seen::Velocity,
            'z' => Seen::Yaw,
            'j' => Seen::Joint,
            'x' => Seen::Exact,
            'h' => Seen::Hand,
            _ => return None,
        })
    }

    /// Entries in one group of this kind.
    pub fn entries(self) -> usize {
        match self {
            Seen::Point | Seen::Velocity | Seen::Hand => 3,
            Seen::Surface => 2,
            Seen::Quaternion => 4,
            Seen::Yaw | Seen::Joint | Seen::Exact => 1,
        }
    }
}

/// One group of task-state entries, `start .. start + seen.entries()`, seen by camera slot `slot`.
#[derive(Debug, Clone, Copy)]
struct Group {
    seen: Seen,
    start: usize,
    slot: usize,
}

/// A hand group: the task-state entries `start .. start + 3` hold the TCP site `site`.
#[derive(Debug, Clone, Copy)]
struct Hand {
    start: usize,
    site: usize,
}

/// Which camera sees each task-state entry and what it is (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct View {
    cameras: Vec<usize>,
    groups: Vec<Group>,
    hands: Vec<Hand>,
    dim: usize,
    surface: bool,
}

/// One camera's terms on this tick: its origin `o`, `R dt` and `ω = R dθ` (world frame).
#[derive(Debug, Clone, Copy, Default)]
struct Terms {
    origin: [f64; 3],
    shift: [f64; 3],
    omega: [f64; 3],
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `R v` for a row-major rotation matrix.
fn rotate(r: &[f64; 9], v: &[f64]) -> [f64; 3] {
    [
        r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
        r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
        r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
    ]
}

/// `exp(ω) ⊗ q` (quaternions w, x, y, z): `q` turned by the rotation vector `ω`.
fn turn(omega: [f64; 3], q: &mut [f64]) {
    let angle = (omega[0] * omega[0] + omega[1] * omega[1] + omega[2] * omega[2]).sqrt();
    // sin(angle / 2) / angle, whose limit at 0 is 1/2 (the exact mode's zero error).
    let k = if angle > 1e-12 {
        (0.5 * angle).sin() / angle
    } else {
        0.5
    };
    let (ew, e) = (
        (0.5 * angle).cos(),
        [k * omega[0], k * omega[1], k * omega[2]],
    );
    let (qw, v) = (q[0], [q[1], q[2], q[3]]);
    let c = cross(e, v);
    q[0] = ew * qw - (e[0] * v[0] + e[1] * v[1] + e[2] * v[2]);
    for a in 0..3 {
        q[1 + a] = ew * v[a] + qw * e[a] + c[a];
    }
}

impl View {
    /// The view from `view_cameras`, `view_slots` and `view_kinds` of a task whose hooks write
    /// `own` entries, followed by its hand groups (one per entry of `tcp_sites` at most, per
    /// camera); every entry checked (its kind, its camera, whole groups, hands last).
    pub fn new(config: &mut Config, own: usize, tcp_sites: &[usize]) -> Result<View> {
        let cameras = config.id_list("view_cameras")?;
        let codes = config.float_list("view_kinds")?;
        let dim = codes.len();
        let slots = config.ids("view_slots", dim)?;
        if cameras.len() > MAX_CAMERAS {
            return Err(Error::invalid(format!(
                "a task's view names at most {MAX_CAMERAS} cameras, got {}",
                cameras.len()
            )));
        }
        if let Some(c) = (1..cameras.len()).find(|&c| cameras[..c].contains(&cameras[c])) {
            return Err(Error::invalid(format!(
                "view_cameras names camera {} twice: one camera has one calibration error",
                cameras[c]
            )));
        }
        if dim < own {
            return Err(Error::shape(
                "task config \"view_kinds\"",
                format!("at least the hooks' {own} entries"),
                dim.to_string(),
            ));
        }
        let mut groups = Vec::new();
        let mut hands = Vec::new();
        let mut per_camera = [0usize; MAX_CAMERAS];
        let mut start = 0;
        while start < dim {
            let seen = Seen::from_code(codes[start]).ok_or_else(|| {
                Error::invalid(format!(
                    "view_kinds[{start}] = {} is not one of the letters p s q v z j x h",
                    codes[start]
                ))
            })?;
            let (end, slot) = (start + seen.entries(), slots[start]);
            let whole =
                end <= dim && (start..end).all(|k| codes[k] == codes[start] && slots[k] == slot);
            if !whole {
                return Err(Error::invalid(format!(
                    "task-state entries {start}..{end}: a group of {} entries of one kind, seen \
                     by one camera",
                    seen.entries()
                )));
            }
            if slot >= cameras.len() {
                return Err(Error::invalid(format!(
                    "view_slots[{start}] = {slot}: the view names {} cameras",
                    cameras.len()
                )));
            }
            if (seen == Seen::Hand) != (start >= own) {
                return Err(Error::invalid(format!(
                    "task-state entries {start}..{end}: the hooks write the first {own} \
                     entries and the hand groups (h) follow them"
                )));
            }
            if seen == Seen::Hand {
                let arm = per_camera[slot];
                let site = *tcp_sites.get(arm).ok_or_else(|| {
                    Error::invalid(format!(
                        "task-state entries {start}..{end}: camera slot {slot}'s hand group \
                         {arm}, but there are {} arms",
                        tcp_sites.len()
                    ))
                })?;
                per_camera[slot] += 1;
                hands.push(Hand { start, site });
            }
            groups.push(Group { seen, start, slot });
            start = end;
        }
        let surface = groups.iter().any(|g| g.seen == Seen::Surface);
        Ok(View {
            cameras,
            groups,
            hands,
            dim,
            surface,
        })
    }

    /// The task state's entries: the hooks' own, then the hands.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The true TCP position of each hand group's arm into `state` (before [`View::apply`]).
    pub fn fill_hands(&self, row: &Row, state: &mut [f64]) {
        for h in &self.hands {
            state[h.start..][..3].copy_from_slice(&row.site(h.site));
        }
    }

    /// The number of cameras (the calibration holds [`CALIBRATION_DIM`] values for each).
    pub fn n_cameras(&self) -> usize {
        self.cameras.len()
    }

    /// Whether a group is a surface point (the hooks' `surface_z` is then needed).
    pub fn has_surface(&self) -> bool {
        self.surface
    }

    /// The camera poses the view reads.
    pub fn needs(&self, n: &mut Needs) {
        for &c in &self.cameras {
            n.camera(c);
        }
        for h in &self.hands {
            n.site(h.site);
        }
    }

    /// The estimate of the noiseless `state` in place: see the module docs. `calibration`
    /// holds [`CALIBRATION_DIM`] values per camera, `jitter` one per entry; `surface_z` is the
    /// height of the surface points (unused without any).
    pub fn apply(
        &self,
        row: &Row,
        calibration: &[f64],
        jitter: &[f64],
        surface_z: f64,
        state: &mut [f64],
    ) {
        let mut terms = [Terms::default(); MAX_CAMERAS];
        for (slot, &cam) in self.cameras.iter().enumerate() {
            let (origin, r) = row.camera(cam);
            let error = &calibration[CALIBRATION_DIM * slot..][..CALIBRATION_DIM];
            terms[slot] = Terms {
                origin,
                shift: rotate(&r, &error[3..]),
                omega: rotate(&r, &error[..3]),
            };
        }
        for g in &self.groups {
            let t = &terms[g.slot];
            let x = &mut state[g.start..][..g.seen.entries()];
            match g.seen {
                Seen::Point | Seen::Surface | Seen::Hand => {
                    let z = if g.seen != Seen::Surface {
                        x[2]
                    } else {
                        surface_z
                    };
                    let rel = [x[0] - t.origin[0], x[1] - t.origin[1], z - t.origin[2]];
                    let turned = cross(t.omega, rel);
                    for (a, v) in x.iter_mut().enumerate() {
                        *v += t.shift[a] + turned[a];
                    }
                }
                Seen::Quaternion => turn(t.omega, x),
                Seen::Velocity => {
                    let turned = cross(t.omega, [x[0], x[1], x[2]]);
                    for (v, d) in x.iter_mut().zip(turned) {
                        *v += d;
                    }
                }
                Seen::Yaw => x[0] += t.omega[2],
                Seen::Joint => {}
                Seen::Exact => continue,
            }
            for (v, e) in x.iter_mut().zip(&jitter[g.start..]) {
                *v += e;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity_row<'a>(cam: &'a [f64], mat: &'a [f64]) -> Row<'a> {
        Row {
            qpos: &[],
            qvel: &[],
            xpos: &[],
            xmat: &[],
            site_xpos: &[],
            geom_xpos: &[],
            geom_xmat: &[],
            sensordata: &[],
            cam_xpos: cam,
            cam_xmat: mat,
        }
    }

    fn view(kinds: &str, slots: &[f64], cameras: &[f64]) -> Result<View> {
        let codes: Vec<f64> = kinds.chars().map(|c| c as u32 as f64).collect();
        let mut c = Config::new([
            ("view_cameras".to_string(), cameras.to_vec()),
            ("view_slots".to_string(), slots.to_vec()),
            ("view_kinds".to_string(), codes),
        ]);
        View::new(&mut c, kinds.chars().filter(|&k| k != 'h').count(), &[5, 6])
    }

    #[test]
    fn groups_must_be_whole_known_and_seen_by_a_named_camera() {
        assert!(view("pppqqqqz", &[0.0; 8], &[0.0]).is_ok());
        let e = view("ppq", &[0.0; 3], &[0.0]).unwrap_err().to_string();
        assert!(e.contains("entries 0..3"), "{e}");
        let e = view("pp", &[0.0; 2], &[0.0]).unwrap_err().to_string();
        assert!(e.contains("entries 0..3"), "{e}");
        let e = view("ppp", &[0.0, 0.0, 1.0], &[0.0, 1.0]).unwrap_err();
        assert!(e.to_string().contains("one camera"), "{e}");
        let e = view("ppw", &[0.0; 3], &[0.0]).unwrap_err().to_string();
        assert!(e.contains("view_kinds[0]") || e.contains("entries"), "{e}");
        let e = view("w", &[0.0], &[0.0]).unwrap_err().to_string();
        assert!(e.contains("view_kinds[0]"), "{e}");
        // Two arms' hands for each of two cameras; a third hand for one camera has no arm.
        assert!(view(
            "xhhhhhhhhhhhh",
            &[[0.0; 7].as_slice(), &[1.0; 6]].concat(),
            &[0.0, 1.0]
        )
        .is_ok());
        let e = view("xhhhhhhhhh", &[0.0; 10], &[0.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("2 arms"), "{e}");
        let e = view("x", &[1.0], &[0.0]).unwrap_err().to_string();
        assert!(e.contains("view_slots[0]"), "{e}");
        let e = view("xx", &[0.0, 1.0], &[2.0, 2.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
        assert!(view("x", &[0.0], &[0.0, 1.0, 2.0, 3.0, 4.0]).is_err());
    }

    #[test]
    fn a_point_moves_by_the_shift_and_the_turn_about_the_camera() {
        // A camera at (0, 0, 1) turned 90 degrees about z: its x axis is the world's y.
        let cam = [0.0, 0.0, 1.0];
        let mat = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let row = identity_row(&cam, &mat);
        let v = view("pppx", &[0.0; 4], &[0.0]).unwrap();
        // dθ = 0.01 rad about the camera's x (the world's y), dt = 2 mm along the camera's x.
        let calibration = [0.01, 0.0, 0.0, 0.002, 0.0, 0.0];
        let mut state = [0.5, 0.0, 1.0, 7.0];
        v.apply(&row, &calibration, &[0.0, 0.0, 0.001, 9.0], 0.0, &mut state);
        // R dt = (0, 0.002, 0); ω = (0, 0.01, 0); ω × (0.5, 0, 0) = (0, 0, -0.005).
        assert_eq!(state[3], 7.0);
        let want = [0.5, 0.002, 1.0 - 0.005 + 0.001];
        for (s, w) in state.iter().zip(want) {
            assert!((s - w).abs() < 1e-15, "{state:?}");
        }
    }

    #[test]
    fn orientations_turn_by_the_same_rotation_and_relative_angles_keep_none() {
        let cam = [0.0, 0.0, 0.0];
        let mat = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let row = identity_row(&cam, &mat);
        let v = view("qqqqzjvvv", &[0.0; 9], &[0.0]).unwrap();
        let calibration = [0.0, 0.0, 0.02, 0.0, 0.0, 0.0];
        let mut state = [1.0, 0.0, 0.0, 0.0, 0.3, 0.4, 1.0, 0.0, 0.0];
        v.apply(&row, &calibration, &[0.0; 9], 0.0, &mut state);
        assert!((state[0] - 0.01_f64.cos()).abs() < 1e-15);
        assert!((state[3] - 0.01_f64.sin()).abs() < 1e-15);
        assert!((state[4] - 0.32).abs() < 1e-15 && state[5] == 0.4);
        assert!((state[7] - 0.02).abs() < 1e-15 && state[6] == 1.0);
    }

    #[test]
    fn no_error_and_no_jitter_leave_the_state_as_it_was() {
        let cam = [0.1, -0.2, 0.7];
        let mat = [0.0, 0.6, 0.8, -1.0, 0.0, 0.0, 0.0, -0.8, 0.6];
        let row = identity_row(&cam, &mat);
        let v = view("pppqqqqvvvzjss", &[0.0; 14], &[0.0]).unwrap();
        let before = [
            0.3, -0.1, 0.05, 0.9, 0.1, -0.3, 0.2, 0.01, -0.02, 0.5, 0.3, 0.4, 0.2, 0.1,
        ];
        let mut state = before;
        v.apply(&row, &[0.0; 6], &[0.0; 14], 0.125, &mut state);
        assert_eq!(state, before);
    }
}
