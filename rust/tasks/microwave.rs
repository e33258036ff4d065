//! Bimanual microwave sequence (`ec2c_gym.tasks.microwave`).
//!
//! No params. Live, each sticky once reached: `opened` (the door opened past its open angle),
//! `grasped` (the object lifted between both fingers), `latched_again` (the door pushed shut and
//! latched after it had been opened). Measurement: `inside` (1 with the object's centre inside
//! the cavity). The mechanism is the latch (an equality constraint): the
//! button pressed to its trigger depth releases it, a door pushed shut after opening re-engages it.

use super::grip::Grip;
use super::{closeness, dist, flag, Config, Fields, Hooks, Kind, Layout, Needs, Row, Verdict};
use crate::error::Result;

/// Scales (m) of the reach and carry terms' closeness.
const REACH_SCALE_M: f64 = 0.1;
const CARRY_SCALE_M: f64 = 0.2;
/// Lift (m) of the object above its rest height, both fingers on it, that counts as grasped.
const GRASPED_LIFT_M: f64 = 0.02;

pub(super) struct Microwave {
    object_qpos: usize,
    object_body: usize,
    button_qpos: usize,
    door_qpos: usize,
    latch: usize,
    button_body: usize,
    grip: Grip,
    trigger: f64,
    open_rad: f64,
    latch_rad: f64,
    cavity_low: [f64; 3],
    cavity_high: [f64; 3],
    cavity_centre: [f64; 3],
    rest_z: f64,
    layout: Layout,
    opened: usize,
    grasped: usize,
    latched_again: usize,
}

fn three(v: Vec<f64>) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

impl Microwave {
    pub(super) fn new(c: &mut Config) -> Result<Microwave> {
        let mut live = Fields::default();
        let opened = live.add("opened", 1, Kind::Bool);
        let grasped = live.add("grasped", 1, Kind::Bool);
        let latched_again = live.add("latched_again", 1, Kind::Bool);
        Ok(Microwave {
            object_qpos: c.id("object_qpos")?,
            object_body: c.id("object_body")?,
            button_qpos: c.id("button_qpos")?,
            door_qpos: c.id("door_qpos")?,
            latch: c.id("latch")?,
            button_body: c.id("button_body")?,
            grip: Grip::new(c)?,
            trigger: c.float("button_trigger")?,
            open_rad: c.float("door_open")?,
            latch_rad: c.float("door_latch")?,
            cavity_low: three(c.floats("cavity_low", 3)?),
            cavity_high: three(c.floats("cavity_high", 3)?),
            cavity_centre: three(c.floats("cavity_centre", 3)?),
            rest_z: c.float("rest_z")?,
            layout: Layout {
                params: Fields::default(),
                live,
            },
            opened,
            grasped,
            latched_again,
        })
    }

    fn inside(&self, p: [f64; 3]) -> bool {
        (0..3).all(|j| self.cavity_low[j] < p[j] && p[j] < self.cavity_high[j])
    }
}

impl Hooks for Microwave {
    fn stage_names(&self) -> &'static [&'static str] {
        &["open", "grasp", "place", "close"]
    }
    fn term_names(&self) -> &'static [&'static str] {
        &[
            "reach_button",
            "button",
            "open",
            "reach_object",
            "grasp",
            "carry",
            "place",
            "close",
            "closed",
            "success",
        ]
    }
    fn measure_names(&self) -> &'static [&'static str] {
        &["inside"]
    }
    fn state_dim(&self) -> usize {
        9
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn needs(&self) -> Needs {
        let mut n = Needs::default();
        n.qpos(self.object_qpos, 7);
        n.qpos(self.button_qpos, 1);
        n.qpos(self.door_qpos, 1);
        n.body(self.object_body);
        n.body(self.button_body);
        self.grip.needs(&mut n);
        n.eq(self.latch);
        n
    }

    fn update(&self, row: &Row, eq: &mut [f64], _: &[f64], live: &mut [f64]) {
        let door = row.qpos[self.door_qpos];
        if eq[self.latch] != 0.0 {
            if row.qpos[self.button_qpos] >= self.trigger && live[self.latched_again] == 0.0 {
                eq[self.latch] = 0.0;
            }
        } else if live[self.opened] != 0.0 && door < self.latch_rad {
            eq[self.latch] = 1.0;
            live[self.latched_again] = 1.0;
        }
        if door >= self.open_rad {
            live[self.opened] = 1.0;
        }
        let lifted = row.body(self.object_body)[2] > self.rest_z + GRASPED_LIFT_M;
        if self.grip.touching(row) && lifted {
            live[self.grasped] = 1.0;
        }
    }

    fn evaluate(&self, row: &Row, _: &[f64], live: &[f64], out: &mut Verdict) {
        let touched = self.grip.touched(row);
        let obj = row.body(self.object_body);
        let inside = self.inside(obj);
        let placed = inside && !touched;
        let opened = live[self.opened] != 0.0;
        let grasped = live[self.grasped] != 0.0;
        let closed = live[self.latched_again] != 0.0;
        let success = opened && grasped && placed && closed;
        let tcp = self.grip.tcp(row);
        let lifted = obj[2] > self.rest_z + GRASPED_LIFT_M;
        let held = lifted && self.grip.held(row);
        let door = row.qpos[self.door_qpos];
        let depth = row.qpos[self.button_qpos];
        let reach_button = closeness(dist(tcp, row.body(self.button_body)), REACH_SCALE_M);
        out.terms.copy_from_slice(&[
            if opened { 1.0 } else { reach_button },
            if opened {
                1.0
            } else {
                (depth.max(0.0) / self.trigger).min(1.0)
            },
            flag(opened),
            if grasped {
                1.0
            } else {
                closeness(dist(tcp, obj), REACH_SCALE_M)
            },
            flag(held),
            flag(grasped) * closeness(dist(obj, self.cavity_centre), CARRY_SCALE_M),
            flag(placed),
            flag(opened && inside) * (1.0 - (door / self.open_rad).min(1.0)),
            flag(closed),
            flag(success),
        ]);
        out.stages
            .copy_from_slice(&[opened, grasped, placed, closed]);
        out.measures[0] = flag(inside);
        out.success = success;
    }

    fn task_state(&self, row: &Row, _: &[f64], _: &[f64], state: &mut [f64]) {
        state[..7].copy_from_slice(&row.qpos[self.object_qpos..self.object_qpos + 7]);
        state[7] = row.qpos[self.button_qpos];
        state[8] = row.qpos[self.door_qpos];
    }
}
