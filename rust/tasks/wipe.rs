//! Surface wiping (`ec2c_gym.tasks.wipe`): erase ink from an unsecured microwave body.
//!
//! Params: `marks` (the ink cells of this episode, one flag per cell), `n_marks`, `start` (the
//! body's x, y at the reset, m). Live: `remaining` (one flag per cell), `n_left`, `centroid`
//! (of the remaining cells in the body's frame, m; the patch centre once none is left),
//! `prev_pad` and `has_prev` (the pad's centre in the body's frame at the previous tick),
//! `pushed` (sticky: the body moved beyond the push limit), `press_ticks` (consecutive ticks
//! of a wipe within the force band, flat), and this tick's measurements: `pressing` (the normal
//! force reaches the erase force), `normal_force` (N), `flat`, `shift` (the body's displacement,
//! m), `pad_uv` (the pad's centre in the body's frame, m) and `pad_height` (above the top, m).
//!
//! A cell is erased when the pad's face covers it on a tick of a sustained wipe: `press_ticks`
//! reached the hold, and the pad slid between the slide limits since the previous tick.

use super::{closeness, flag, Config, Fields, Hooks, Kind, Layout, Needs, Row, Verdict};
use crate::error::{Error, Result};

/// Scale (m) of the reach term's closeness.
const REACH_SCALE_M: f64 = 0.1;

pub(super) struct Wipe {
    body: usize,
    body_qpos: usize,
    pad: usize,
    pad_sensor: usize,
    cell_x: Vec<f64>,
    cell_y: Vec<f64>,
    pad_half: [f64; 2],
    flat_cos: f64,
    erase_force: f64,
    erase_force_max: f64,
    hold_ticks: f64,
    slide_min: f64,
    slide_max: f64,
    push_limit: f64,
    top_z: f64,
    patch_centre: [f64; 2],
    layout: Layout,
    p: Params,
    l: Live,
}

struct Params {
    n_marks: usize,
    start: usize,
}

struct Live {
    remaining: usize,
    n_left: usize,
    centroid: usize,
    prev_pad: usize,
    has_prev: usize,
    pushed: usize,
    press_ticks: usize,
    pressing: usize,
    normal_force: usize,
    flat: usize,
    shift: usize,
    pad_uv: usize,
    pad_height: usize,
}

/// The sum as numpy's pairwise summation computes it for fewer than 128 values (eight partial
/// sums), so that the centroid equals the one numpy computes for the same cells.
pub(super) fn numpy_sum(v: &[f64]) -> f64 {
    if v.len() < 8 {
        return v.iter().fold(0.0, |s, x| s + x);
    }
    let mut r = [0.0; 8];
    r.copy_from_slice(&v[..8]);
    let whole = v.len() - v.len() % 8;
    for chunk in v[8..whole].chunks_exact(8) {
        for (acc, x) in r.iter_mut().zip(chunk) {
            *acc += x;
        }
    }
    let mut s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for x in &v[whole..] {
        s += x;
    }
    s
}

impl Wipe {
    pub(super) fn new(c: &mut Config) -> Result<Wipe> {
        let cell_x = c.float_list("cell_x")?;
        let cell_y = c.floats("cell_y", cell_x.len())?;
        if cell_x.is_empty() || cell_x.len() > 128 {
            return Err(Error::invalid(format!(
                "task config \"cell_x\": 1 to 128 ink cells, got {}",
                cell_x.len()
            )));
        }
        let cells = cell_x.len();
        let mut params = Fields::default();
        params.add("marks", cells, Kind::Bool);
        let p = Params {
            n_marks: params.add("n_marks", 1, Kind::Int),
            start: params.add("start", 2, Kind::Float),
        };
        let mut live = Fields::default();
        let l = Live {
            remaining: live.add("remaining", cells, Kind::Bool),
            n_left: live.add("n_left", 1, Kind::Int),
            centroid: live.add("centroid", 2, Kind::Float),
            prev_pad: live.add("prev_pad", 2, Kind::Float),
            has_prev: live.add("has_prev", 1, Kind::Bool),
            pushed: live.add("pushed", 1, Kind::Bool),
            press_ticks: live.add("press_ticks", 1, Kind::Int),
            pressing: live.add("pressing", 1, Kind::Bool),
            normal_force: live.add("normal_force", 1, Kind::Float),
            flat: live.add("flat", 1, Kind::Bool),
            shift: live.add("shift", 1, Kind::Float),
            pad_uv: live.add("pad_uv", 2, Kind::Float),
            pad_height: live.add("pad_height", 1, Kind::Float),
        };
        let half = c.floats("pad_half", 2)?;
        let centre = c.floats("patch_centre", 2)?;
        Ok(Wipe {
            body: c.id("body")?,
            body_qpos: c.id("body_qpos")?,
            pad: c.id("pad")?,
            pad_sensor: c.id("pad_sensor")?,
            cell_x,
            cell_y,
            pad_half: [half[0], half[1]],
            flat_cos: c.float("flat_cos")?,
            erase_force: c.float("erase_force")?,
            erase_force_max: c.float("erase_force_max")?,
            hold_ticks: c.float("hold_ticks")?,
            slide_min: c.float("slide_min_step")?,
            slide_max: c.float("slide_max_step")?,
            push_limit: c.float("push_limit")?,
            top_z: c.float("top_z")?,
            patch_centre: [centre[0], centre[1]],
            layout: Layout { params, live },
            p,
            l,
        })
    }

    /// Erase the remaining cells under the pad's face, centred at (u, v) in the body's frame.
    fn erase(&self, r: &[f64; 9], g: &[f64; 9], u: f64, v: f64, live: &mut [f64]) {
        // The pad's x axis in the body's frame gives their relative yaw.
        let c = r[0] * g[0] + r[3] * g[3] + r[6] * g[6];
        let s = r[1] * g[0] + r[4] * g[3] + r[7] * g[6];
        let mut erased = 0.0;
        for (j, (x, y)) in self.cell_x.iter().zip(&self.cell_y).enumerate() {
            let cell = &mut live[self.l.remaining + j];
            let (dx, dy) = (x - u, y - v);
            let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
            if *cell != 0.0 && lx.abs() < self.pad_half[0] && ly.abs() < self.pad_half[1] {
                *cell = 0.0;
                erased += 1.0;
            }
        }
        live[self.l.n_left] -= erased;
    }

    fn centroid(&self, live: &mut [f64]) {
        let n = self.cell_x.len();
        let (mut xs, mut ys, mut k) = ([0.0; 128], [0.0; 128], 0);
        for j in 0..n {
            if live[self.l.remaining + j] != 0.0 {
                xs[k] = self.cell_x[j];
                ys[k] = self.cell_y[j];
                k += 1;
            }
        }
        let c = if k == 0 {
            self.patch_centre
        } else {
            [
                numpy_sum(&xs[..k]) / k as f64,
                numpy_sum(&ys[..k]) / k as f64,
            ]
        };
        live[self.l.centroid..self.l.centroid + 2].copy_from_slice(&c);
    }
}

impl Hooks for Wipe {
    fn stage_names(&self) -> &'static [&'static str] {
        &["pressing", "effective", "strict", "pushed_away"]
    }
    fn term_names(&self) -> &'static [&'static str] {
        &["reach", "press", "erase", "shift", "success"]
    }
    fn state_dim(&self) -> usize {
        10
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn needs(&self) -> Needs {
        let mut n = Needs::default();
        n.body(self.body);
        n.body_mat(self.body);
        n.qpos(self.body_qpos, 7);
        n.geom(self.pad);
        n.sensor(self.pad_sensor, 4);
        n
    }

    fn update(&self, row: &Row, _: &mut [f64], params: &[f64], live: &mut [f64]) {
        let l = &self.l;
        let [cx, cy, cz] = row.body(self.body);
        let r = row.body_mat(self.body);
        let [px, py, pz] = row.geom(self.pad);
        // Pad centre in the body's frame (R^T (p - c)).
        let (dx, dy, dz) = (px - cx, py - cy, pz - cz);
        let u = r[0] * dx + r[3] * dy + r[6] * dz;
        let v = r[1] * dx + r[4] * dy + r[7] * dz;
        live[l.pad_height] = r[2] * dx + r[5] * dy + r[8] * dz - self.top_z;
        let f = &row.sensordata[self.pad_sensor..self.pad_sensor + 4];
        // Normal force: the net force along the top's normal (the body's z axis).
        let normal = if f[0] != 0.0 {
            (r[2] * f[1] + r[5] * f[2] + r[8] * f[3]).abs()
        } else {
            0.0
        };
        let pressing = normal >= self.erase_force;
        let g = row.geom_mat(self.pad);
        let flat = r[2] * g[2] + r[5] * g[5] + r[8] * g[8] >= self.flat_cos;
        live[l.pressing] = flag(pressing);
        live[l.normal_force] = normal;
        live[l.flat] = flag(flat);
        let wiping = pressing && normal <= self.erase_force_max && flat;
        live[l.press_ticks] = if wiping {
            live[l.press_ticks] + 1.0
        } else {
            0.0
        };
        let had_prev = live[l.has_prev] != 0.0;
        let (pu, pv) = (live[l.prev_pad], live[l.prev_pad + 1]);
        live[l.prev_pad..l.prev_pad + 2].copy_from_slice(&[u, v]);
        live[l.pad_uv..l.pad_uv + 2].copy_from_slice(&[u, v]);
        live[l.has_prev] = 1.0;
        if live[l.press_ticks] >= self.hold_ticks && live[l.n_left] != 0.0 && had_prev {
            let step = (u - pu).hypot(v - pv);
            if self.slide_min <= step && step <= self.slide_max {
                self.erase(&r, &g, u, v, live);
            }
        }
        self.centroid(live);
        let start = &params[self.p.start..];
        let shift = (cx - start[0]).hypot(cy - start[1]);
        live[l.shift] = shift;
        if shift > self.push_limit {
            live[l.pushed] = 1.0;
        }
    }

    fn evaluate(&self, _: &Row, params: &[f64], live: &[f64], out: &mut Verdict) {
        let l = &self.l;
        let n_left = live[l.n_left];
        let fraction = 1.0 - n_left / params[self.p.n_marks];
        let strict = n_left == 0.0;
        let pushed = live[l.pushed] != 0.0;
        let success = strict && !pushed;
        let (u, v) = (live[l.pad_uv], live[l.pad_uv + 1]);
        let (gu, gv) = (live[l.centroid], live[l.centroid + 1]);
        let force = live[l.normal_force];
        let in_band = live[l.flat] != 0.0 && force <= self.erase_force_max;
        let reach = (u - gu).hypot(v - gv).hypot(live[l.pad_height]);
        out.terms.copy_from_slice(&[
            closeness(reach, REACH_SCALE_M),
            if in_band {
                (force / self.erase_force).min(1.0)
            } else {
                0.0
            },
            fraction,
            live[l.shift] / self.push_limit,
            flag(success),
        ]);
        out.stages
            .copy_from_slice(&[live[l.pressing] != 0.0, fraction > 0.5, strict, pushed]);
        out.success = success;
        out.failed = pushed;
    }

    fn task_state(&self, row: &Row, params: &[f64], live: &[f64], state: &mut [f64]) {
        let [cx, cy, _] = row.body(self.body);
        let r = row.body_mat(self.body);
        let (gu, gv) = (live[self.l.centroid], live[self.l.centroid + 1]);
        state[..7].copy_from_slice(&row.qpos[self.body_qpos..self.body_qpos + 7]);
        state[7] = cx + r[0] * gu + r[1] * gv + r[2] * self.top_z;
        state[8] = cy + r[3] * gu + r[4] * gv + r[5] * self.top_z;
        state[9] = live[self.l.n_left] / params[self.p.n_marks];
    }

    /// The height of the ink centroid (the task state's surface point) on the body's top.
    fn surface_z(&self, row: &Row, _: &[f64], live: &[f64]) -> f64 {
        let r = row.body_mat(self.body);
        let (gu, gv) = (live[self.l.centroid], live[self.l.centroid + 1]);
        row.body(self.body)[2] + r[6] * gu + r[7] * gv + r[8] * self.top_z
    }
}
