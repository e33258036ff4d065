//! Conveyor weight sorting (`ec2c_gym.tasks.conveyor`).
//!
//! Params: `heavy` (the box's mass class), `object_mass` (kg). Live: `grasped` (sticky: the box
//! has been lifted between both fingers; only a carried box is sorted).

use super::grip::Grip;
use super::{closeness, dist, flag, Config, Fields, Hooks, Kind, Layout, Needs, Row, Verdict};
use crate::error::Result;

/// Scales (m) of the reach and carry terms' closeness.
const REACH_SCALE_M: f64 = 0.1;
const CARRY_SCALE_M: f64 = 0.2;

pub(super) struct Conveyor {
    obj_qpos: usize,
    obj_qvel: usize,
    grip: Grip,
    rest_z: f64,
    lift_height: f64,
    carry_lift: f64,
    rim_z: f64,
    bin_half: f64,
    /// Light bin then heavy bin: centre x, y and floor z each.
    bins: [f64; 6],
    layout: Layout,
    heavy: usize,
    grasped: usize,
}

impl Conveyor {
    pub(super) fn new(c: &mut Config) -> Result<Conveyor> {
        let mut params = Fields::default();
        let heavy = params.add("heavy", 1, Kind::Bool);
        params.add("object_mass", 1, Kind::Float);
        let mut live = Fields::default();
        let grasped = live.add("grasped", 1, Kind::Bool);
        let mut bins = [0.0; 6];
        bins.copy_from_slice(&c.floats("bins", 6)?);
        Ok(Conveyor {
            obj_qpos: c.id("object_qpos")?,
            obj_qvel: c.id("object_qvel")?,
            grip: Grip::new(c)?,
            rest_z: c.float("rest_z")?,
            lift_height: c.float("lift_height")?,
            carry_lift: c.float("carry_lift")?,
            rim_z: c.float("rim_z")?,
            bin_half: c.float("bin_half")?,
            bins,
            layout: Layout { params, live },
            heavy,
            grasped,
        })
    }

    fn in_bin(&self, x: f64, y: f64, bin: usize) -> bool {
        let b = &self.bins[3 * bin..];
        (x - b[0]).abs() < self.bin_half && (y - b[1]).abs() < self.bin_half
    }
}

impl Hooks for Conveyor {
    fn stage_names(&self) -> &'static [&'static str] {
        &["grasped", "placed", "sorted"]
    }
    fn term_names(&self) -> &'static [&'static str] {
        &["reach", "grasp", "lift", "carry", "place", "success"]
    }
    fn state_dim(&self) -> usize {
        16
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn needs(&self) -> Needs {
        let mut n = Needs::default();
        n.qpos(self.obj_qpos, 7);
        n.qvel(self.obj_qvel, 3);
        self.grip.needs(&mut n);
        n
    }

    fn update(&self, row: &Row, _: &mut [f64], _: &[f64], live: &mut [f64]) {
        let lifted = row.qpos[self.obj_qpos + 2] - self.rest_z > self.lift_height;
        let grasped = live[self.grasped] != 0.0 || (lifted && self.grip.touching(row));
        live[self.grasped] = flag(grasped);
    }

    fn evaluate(&self, row: &Row, params: &[f64], live: &[f64], out: &mut Verdict) {
        let q = &row.qpos[self.obj_qpos..];
        let (x, y, z) = (q[0], q[1], q[2]);
        let touching = self.grip.touching(row);
        let carried = live[self.grasped] != 0.0;
        let heavy = params[self.heavy] != 0.0;
        let lift = z - self.rest_z;
        // Only a box the arm carried there counts: one knocked off the belt was not sorted.
        let in_bin = z < self.rim_z && !touching && carried;
        let in_light = in_bin && self.in_bin(x, y, 0);
        let in_heavy = in_bin && self.in_bin(x, y, 1);
        let placed = in_light || in_heavy;
        let sorted = if heavy { in_heavy } else { in_light };
        let target = &self.bins[if heavy { 3 } else { 0 }..];
        // Once the box has been carried, reaching for it is done: releasing it over a bin
        // must not cost the reach term.
        let held = touching && self.grip.around(row);
        let to_bin = (x - target[0]).hypot(y - target[1]);
        let reach = if carried {
            1.0
        } else {
            closeness(dist(self.grip.tcp(row), [x, y, z]), REACH_SCALE_M)
        };
        out.terms.copy_from_slice(&[
            reach,
            flag(held),
            flag(held) * (lift.max(0.0) / self.carry_lift).min(1.0),
            flag(held && lift > self.lift_height) * closeness(to_bin, CARRY_SCALE_M),
            flag(placed),
            flag(sorted),
        ]);
        out.stages.copy_from_slice(&[carried, placed, sorted]);
        out.success = sorted;
    }

    fn task_state(&self, row: &Row, _: &[f64], _: &[f64], state: &mut [f64]) {
        state[..7].copy_from_slice(&row.qpos[self.obj_qpos..self.obj_qpos + 7]);
        state[7..10].copy_from_slice(&row.qvel[self.obj_qvel..self.obj_qvel + 3]);
        state[10..].copy_from_slice(&self.bins);
    }
}
