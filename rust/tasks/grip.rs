//! The grasp of the arm that grasps (`ec2c_gym.tasks.base.grip_config`): its finger slides, the
//! two touch sensors on the object, its TCP site and the object's width across the fingers.
//!
//! A grasp is both touch sensors reading contact with the gripper open at least half the
//! object's width: closed fingers pressing on the object's top touch it too, and do not hold it.

use super::{Config, Needs, Row};
use crate::error::Result;
use crate::stack::gripper_width;

pub(super) struct Grip {
    touch: [usize; 2],
    fingers: [usize; 2],
    tcp: usize,
    width: f64,
}

impl Grip {
    /// The config keys `touch`, `fingers`, `tcp` and `object_width`.
    pub(super) fn new(c: &mut Config) -> Result<Grip> {
        Ok(Grip {
            touch: c.id_pair("touch")?,
            fingers: c.id_pair("fingers")?,
            tcp: c.id("tcp")?,
            width: c.float("object_width")?,
        })
    }

    pub(super) fn needs(&self, n: &mut Needs) {
        n.site(self.tcp);
        for (&t, &f) in self.touch.iter().zip(&self.fingers) {
            n.sensor(t, 1);
            n.qpos(f, 1);
        }
    }

    /// Both touch sensors read contact.
    pub(super) fn touching(&self, row: &Row) -> bool {
        row.sensordata[self.touch[0]] > 0.0 && row.sensordata[self.touch[1]] > 0.0
    }

    /// Either touch sensor reads contact.
    pub(super) fn touched(&self, row: &Row) -> bool {
        row.sensordata[self.touch[0]] > 0.0 || row.sensordata[self.touch[1]] > 0.0
    }

    /// The gripper, measured as the robot stack reads E's width, is open at least half the
    /// object's width.
    pub(super) fn around(&self, row: &Row) -> bool {
        gripper_width(row.qpos, self.fingers) >= 0.5 * self.width
    }

    /// The object is held: touching and around.
    pub(super) fn held(&self, row: &Row) -> bool {
        self.touching(row) && self.around(row)
    }

    /// The TCP's position.
    pub(super) fn tcp(&self, row: &Row) -> [f64; 3] {
        row.site(self.tcp)
    }
}
