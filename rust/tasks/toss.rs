//! Dynamic tossing (`ec2c_gym.tasks.toss`).
//!
//! Params: `bin_xy` (the bin's centre, m). Live: `grasped` (sticky: the cube has been lifted
//! between both fingers; only a thrown cube lands).

use super::grip::Grip;
use super::{closeness, dist, flag, Config, Fields, Hooks, Kind, Layout, Needs, Row, Verdict};
use crate::error::Result;

/// Scales (m) of the reach and toward terms' closeness.
const REACH_SCALE_M: f64 = 0.1;
const TOWARD_SCALE_M: f64 = 0.2;
/// Lift (m) of the cube above its rest height, both fingers on it, that counts as grasped.
const GRASPED_LIFT_M: f64 = 0.01;
/// Height (m) above the bin's floor of the point the toward term aims the cube at.
const AIM_ABOVE_FLOOR_M: f64 = 0.1;

pub(super) struct Toss {
    cube_qpos: usize,
    cube_qvel: usize,
    cube_body: usize,
    grip: Grip,
    cube_half: f64,
    bin_half: f64,
    floor_z: f64,
    rim_z: f64,
    rest_speed: f64,
    rest_angvel: f64,
    layout: Layout,
    bin_xy: usize,
    grasped: usize,
}

impl Toss {
    pub(super) fn new(c: &mut Config) -> Result<Toss> {
        let mut params = Fields::default();
        let bin_xy = params.add("bin_xy", 2, Kind::Float);
        let mut live = Fields::default();
        let grasped = live.add("grasped", 1, Kind::Bool);
        Ok(Toss {
            cube_qpos: c.id("cube_qpos")?,
            cube_qvel: c.id("cube_qvel")?,
            cube_body: c.id("cube_body")?,
            grip: Grip::new(c)?,
            cube_half: c.float("cube_half")?,
            bin_half: c.float("bin_half")?,
            floor_z: c.float("floor_z")?,
            rim_z: c.float("rim_z")?,
            rest_speed: c.float("rest_speed")?,
            rest_angvel: c.float("rest_angvel")?,
            layout: Layout { params, live },
            bin_xy,
            grasped,
        })
    }
}

impl Hooks for Toss {
    fn stage_names(&self) -> &'static [&'static str] {
        &["grasped", "in_bin", "resting", "landed"]
    }
    fn term_names(&self) -> &'static [&'static str] {
        &["reach", "grasp", "toward", "inside", "success"]
    }
    fn state_dim(&self) -> usize {
        13
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn needs(&self) -> Needs {
        let mut n = Needs::default();
        n.qpos(self.cube_qpos, 7);
        n.qvel(self.cube_qvel, 6);
        n.body(self.cube_body);
        self.grip.needs(&mut n);
        n
    }

    fn update(&self, row: &Row, _: &mut [f64], _: &[f64], live: &mut [f64]) {
        let lifted = row.body(self.cube_body)[2] > self.cube_half + GRASPED_LIFT_M;
        if self.grip.touching(row) && lifted {
            live[self.grasped] = 1.0;
        }
    }

    fn evaluate(&self, row: &Row, params: &[f64], live: &[f64], out: &mut Verdict) {
        let cube = row.body(self.cube_body);
        let [x, y, z] = cube;
        let v = &row.qvel[self.cube_qvel..self.cube_qvel + 6];
        let grasped = self.grip.touching(row) && z > self.cube_half + GRASPED_LIFT_M;
        let (bx, by) = (params[self.bin_xy], params[self.bin_xy + 1]);
        let inside = (x - bx).abs() < self.bin_half
            && (y - by).abs() < self.bin_half
            && self.floor_z < z
            && z < self.rim_z;
        let resting = v[0] * v[0] + v[1] * v[1] + v[2] * v[2] < self.rest_speed * self.rest_speed
            && v[3] * v[3] + v[4] * v[4] + v[5] * v[5] < self.rest_angvel * self.rest_angvel;
        // Only a cube the arm held and threw lands: one swatted off the table does not.
        let thrown = live[self.grasped] != 0.0;
        let success = inside && resting && thrown;
        // Once the cube has been held, reaching for it is done: the throw must not cost it.
        let reach = if thrown {
            1.0
        } else {
            closeness(dist(self.grip.tcp(row), cube), REACH_SCALE_M)
        };
        let aim = [bx, by, self.floor_z + AIM_ABOVE_FLOOR_M];
        out.terms.copy_from_slice(&[
            reach,
            flag(grasped && self.grip.around(row)),
            flag(thrown) * closeness(dist(cube, aim), TOWARD_SCALE_M),
            flag(inside),
            flag(success),
        ]);
        out.stages
            .copy_from_slice(&[grasped, inside, resting, success]);
        out.success = success;
    }

    fn task_state(&self, row: &Row, params: &[f64], _: &[f64], state: &mut [f64]) {
        state[..7].copy_from_slice(&row.qpos[self.cube_qpos..self.cube_qpos + 7]);
        state[7..10].copy_from_slice(&row.qvel[self.cube_qvel..self.cube_qvel + 3]);
        state[10] = params[self.bin_xy];
        state[11] = params[self.bin_xy + 1];
        state[12] = self.floor_z;
    }
}
