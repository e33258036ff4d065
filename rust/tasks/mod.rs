//! Task hooks, compiled: what a task does after each physics tick, over N simulations at once.
//!
//! A task (plug insertion, conveyor sorting, microwave, tossing, wiping, or the characterisation
//! rig's `fixture`) is built once per model from a [`Config`]: the ids its hooks read (bodies,
//! sites, geoms, sensor addresses, `qpos` addresses) and the constants the Python task layer owns
//! (heights, bin centres, thresholds), by name. Its per-episode state is two flat `f64` vectors
//! per simulation whose named fields the task's [`Layout`] lists:
//!
//! * `params`: fixed for the episode, written by the Python reset (socket yaw, hole positions,
//!   the ink marks...); the hooks only read them;
//! * `live`: what the mechanisms carry from tick to tick (sticky stages, the door latch's
//!   history, erased cells...); only [`Task::tick`] with `update` writes them.
//!
//! Booleans are stored as 0.0 / 1.0 and counts as whole numbers, so a record is one array that
//! copies, compares and slices like any other.
//!
//! # One tick of environment `i` ([`Task::tick`])
//!
//! 1. with `update`: the mechanisms (`live[i]`, and `eq_active[i]` for a latch);
//! 2. the evaluation, pure: the stage flags in [`Task::stage_names`] order, success, failure
//!    (the episode terminates), the reward terms in [`Task::term_names`] order (unweighted), and
//!    the task's measurements ([`Task::measure_names`]);
//! 3. the task state as its cameras see it ([`perception`]): the noiseless state (the hooks'
//!    entries, then the TCP of each arm a camera sees, its hand groups), moved by
//!    environment `i`'s per-episode camera calibration errors (`calibration`, (N, cameras, 6))
//!    at the cameras' current poses, plus row `ticks[i] % T` of its jitter table (N, T, D);
//! 4. the TCP wrench of every arm (force, then torque about the TCP point, in the arm's base
//!    frame): the negated sum of the arm's contact sensors (`[found, force 3, torque 3,
//!    centroid 3]` in the world frame, what the gripper exerts on the rest);
//! 5. the reward: `sum(w_k * t_k)` and each weighted term, summed left to right.
//!
//! The weighted terms and the stage flags are written term-major, `(K, N)` and `(S, N)`: each
//! term's or stage's N values are one contiguous row, as a vector env's info holds them.
//!
//! Only the environments in `ids` (strictly increasing) are touched; the outputs of the others
//! stay as the caller passed them. Every input is validated (field widths against the ids the
//! task reads, the record's length, the outputs' sizes, the noise tables, the weights) before
//! anything is written, so an error leaves every array as it was, and no index can panic.
//!
//! # Arrays
//!
//! [`Rows`] are the MjData fields of the N simulations: row `i` is `data[i * stride ..][..width]`
//! (the vector env's `mujoco.batch` views, or one `MjData`'s field as a single row). Positions
//! are `3 * id` into `xpos`, `site_xpos`, `geom_xpos`, `cam_xpos`; rotation matrices `9 * id`
//! (row-major) into `xmat`, `geom_xmat`, `cam_xmat`.

mod arrays;
mod conveyor;
mod grip;
mod microwave;
pub mod perception;
mod plug;
mod record;
mod toss;
pub(crate) mod wipe;
mod wrench;

pub use arrays::{Needs, Row, Rows, RowsMut, Sim};
pub use perception::{View, CALIBRATION_DIM, MAX_CAMERAS};
pub use record::{Config, Field, Fields, Kind, Layout};
use wrench::{tcp_wrench, WrenchArm, CONTACT_SENSOR_DIM};

use crate::error::{Error, Result};

/// What the evaluation of one environment writes.
#[derive(Debug)]
pub struct Verdict<'a> {
    /// Stage flags, [`Task::stage_names`] order.
    pub stages: &'a mut [bool],
    /// Reward terms, unweighted, [`Task::term_names`] order.
    pub terms: &'a mut [f64],
    /// Measurements, [`Task::measure_names`] order.
    pub measures: &'a mut [f64],
    pub success: bool,
    pub failed: bool,
}

/// The hooks of one kind of task; the dispatch behind [`Task`].
trait Hooks: Send + Sync {
    fn stage_names(&self) -> &'static [&'static str];
    fn term_names(&self) -> &'static [&'static str];
    fn measure_names(&self) -> &'static [&'static str] {
        &[]
    }
    fn state_dim(&self) -> usize;
    fn layout(&self) -> &Layout;
    fn needs(&self) -> Needs;
    /// The mechanisms: may write `live` and `eq`.
    fn update(&self, row: &Row, eq: &mut [f64], params: &[f64], live: &mut [f64]);
    fn evaluate(&self, row: &Row, params: &[f64], live: &[f64], out: &mut Verdict);
    fn task_state(&self, row: &Row, params: &[f64], live: &[f64], state: &mut [f64]);
    /// The height (m, world) of the task state's surface points (kind `s`, an x, y pair; see
    /// [`perception`]): by default the table top, z = 0.
    fn surface_z(&self, _: &Row, _: &[f64], _: &[f64]) -> f64 {
        0.0
    }
}

/// 1 at distance 0, falling smoothly to 0: `1 - tanh(distance / scale)` (a reaching term).
fn closeness(distance: f64, scale: f64) -> f64 {
    1.0 - (distance / scale).tanh()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    (x * x + y * y + z * z).sqrt()
}

fn flag(on: bool) -> f64 {
    if on {
        1.0
    } else {
        0.0
    }
}

/// The fixture: a rig without a task (nothing to evaluate, one zero `success` term).
struct Fixture {
    layout: Layout,
}

impl Hooks for Fixture {
    fn stage_names(&self) -> &'static [&'static str] {
        &[]
    }
    fn term_names(&self) -> &'static [&'static str] {
        &["success"]
    }
    fn state_dim(&self) -> usize {
        0
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn needs(&self) -> Needs {
        Needs::default()
    }
    fn update(&self, _: &Row, _: &mut [f64], _: &[f64], _: &mut [f64]) {}
    fn evaluate(&self, _: &Row, _: &[f64], _: &[f64], out: &mut Verdict) {
        out.terms[0] = 0.0;
    }
    fn task_state(&self, _: &Row, _: &[f64], _: &[f64], _: &mut [f64]) {}
}

/// Where [`Task::tick`] writes, N rows each (the caller's arrays).
#[derive(Debug)]
pub struct TickOutputs<'a> {
    /// (N,)
    pub reward: &'a mut [f64],
    /// (terms, N): term-major, so that each term's N values are one contiguous row
    pub weighted: &'a mut [f64],
    /// (stages, N): stage-major, likewise
    pub stages: &'a mut [bool],
    /// (N,)
    pub success: &'a mut [bool],
    /// (N,)
    pub failed: &'a mut [bool],
    /// (N, measures)
    pub measures: &'a mut [f64],
    /// (N, state_dim)
    pub state: &'a mut [f64],
    /// (N, 6 * arms)
    pub wrench: &'a mut [f64],
}

/// The perception noise: (N, T, state_dim) jitter tables, each environment's tick and its
/// (N, cameras, [`CALIBRATION_DIM`]) per-episode camera calibration errors.
#[derive(Debug, Clone, Copy)]
pub struct Noise<'a> {
    pub table: &'a [f64],
    pub ticks_per_table: usize,
    pub ticks: &'a [i64],
    pub calibration: &'a [f64],
}

/// What [`Task::tick`] reads.
#[derive(Debug, Clone, Copy)]
pub struct TickInputs<'a> {
    pub sim: Sim<'a>,
    /// (N, params)
    pub params: Rows<'a>,
    /// The environments to run, strictly increasing.
    pub ids: &'a [usize],
    /// Run the mechanisms first (a step); without, the evaluation alone (pure).
    pub update: bool,
    /// The reward weights, one per term.
    pub weights: &'a [f64],
    pub noise: Noise<'a>,
}

/// One kind of task bound to one model: see the module docs.
pub struct Task {
    kind: String,
    hooks: Box<dyn Hooks>,
    view: View,
    arms: Vec<WrenchArm>,
    needs: Needs,
}

impl std::fmt::Debug for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Task({:?})", self.kind)
    }
}

/// The most stages or reward terms a task may have.
const MAX_TERMS: usize = 16;

/// The task kinds [`Task::new`] knows.
pub const KINDS: [&str; 6] = ["plug", "conveyor", "microwave", "toss", "wipe", "fixture"];

impl Task {
    /// The task `kind` (one of [`KINDS`]) from its config. Besides the kind's own keys, every
    /// config holds the arms' wrench inputs: `arm_tcp` and `arm_base` (one site / body id per
    /// arm), `arm_sensor_counts` (contact sensors per arm) and `arm_sensors` (their
    /// `sensordata` addresses, arm after arm), and the task state's view: `view_cameras`,
    /// `view_slots` and `view_kinds` ([`perception`]).
    pub fn new(kind: &str, mut config: Config) -> Result<Task> {
        let tcp = config.id_list("arm_tcp")?;
        let n_arms = tcp.len();
        let base = config.ids("arm_base", n_arms)?;
        let counts = config.ids("arm_sensor_counts", n_arms)?;
        let total: usize = counts.iter().sum();
        let adrs = config.ids("arm_sensors", total)?;
        let mut arms = Vec::with_capacity(n_arms);
        let mut next = 0;
        for a in 0..n_arms {
            arms.push(WrenchArm {
                tcp_site: tcp[a],
                base_body: base[a],
                sensors: adrs[next..next + counts[a]].to_vec(),
            });
            next += counts[a];
        }
        let hooks: Box<dyn Hooks> = match kind {
            "plug" => Box::new(plug::Plug::new(&mut config)?),
            "conveyor" => Box::new(conveyor::Conveyor::new(&mut config)?),
            "microwave" => Box::new(microwave::Microwave::new(&mut config)?),
            "toss" => Box::new(toss::Toss::new(&mut config)?),
            "wipe" => Box::new(wipe::Wipe::new(&mut config)?),
            "fixture" => Box::new(Fixture {
                layout: Layout::default(),
            }),
            _ => {
                return Err(Error::invalid(format!(
                    "unknown task kind {kind:?}; known: {KINDS:?}"
                )))
            }
        };
        let view = View::new(&mut config, hooks.state_dim(), &tcp)?;
        config.finish()?;
        if hooks.term_names().len() > MAX_TERMS || hooks.stage_names().len() > MAX_TERMS {
            return Err(Error::invalid(format!(
                "a task has at most {MAX_TERMS} terms and stages"
            )));
        }
        let mut needs = hooks.needs();
        view.needs(&mut needs);
        for arm in &arms {
            needs.site(arm.tcp_site);
            needs.body_mat(arm.base_body);
            for &s in &arm.sensors {
                needs.sensor(s, CONTACT_SENSOR_DIM);
            }
        }
        Ok(Task {
            kind: kind.to_string(),
            hooks,
            view,
            arms,
            needs,
        })
    }

    pub fn kind(&self) -> &str {
        &self.kind
    }
    pub fn stage_names(&self) -> &'static [&'static str] {
        self.hooks.stage_names()
    }
    pub fn term_names(&self) -> &'static [&'static str] {
        self.hooks.term_names()
    }
    pub fn measure_names(&self) -> &'static [&'static str] {
        self.hooks.measure_names()
    }
    /// The task state's entries: the hooks' own, then the hand groups ([`perception`]).
    pub fn state_dim(&self) -> usize {
        self.view.dim()
    }
    pub fn layout(&self) -> &Layout {
        self.hooks.layout()
    }
    pub fn n_arms(&self) -> usize {
        self.arms.len()
    }
    /// The cameras of the task state's view (each has a calibration error per episode).
    pub fn n_cameras(&self) -> usize {
        self.view.n_cameras()
    }
    /// The minimum field widths (one past the largest index the hooks read).
    pub fn needs(&self) -> Needs {
        self.needs
    }

    fn check(
        &self,
        input: &TickInputs,
        eq: &RowsMut,
        live: &RowsMut,
        out: &TickOutputs,
    ) -> Result<usize> {
        let TickInputs {
            sim,
            params,
            ids,
            weights,
            noise,
            ..
        } = *input;
        let n = sim.qpos.n;
        let nd = self.needs;
        let fields = [
            ("qpos", sim.qpos, nd.qpos),
            ("qvel", sim.qvel, nd.qvel),
            ("xpos", sim.xpos, nd.xpos),
            ("xmat", sim.xmat, nd.xmat),
            ("site_xpos", sim.site_xpos, nd.site_xpos),
            ("geom_xpos", sim.geom_xpos, nd.geom_xpos),
            ("geom_xmat", sim.geom_xmat, nd.geom_xmat),
            ("sensordata", sim.sensordata, nd.sensordata),
            ("cam_xpos", sim.cam_xpos, nd.cam_xpos),
            ("cam_xmat", sim.cam_xmat, nd.cam_xmat),
        ];
        for (what, rows, need) in fields {
            if rows.n != n || rows.width < need {
                return Err(Error::shape(
                    what,
                    format!("{n} rows of at least {need} values"),
                    format!("{} rows of {}", rows.n, rows.width),
                ));
            }
        }
        let layout = self.layout();
        let sized = [
            ("eq_active", eq.n, eq.width, nd.eq_active, false),
            ("params", params.n, params.width, layout.params.len(), true),
            ("live", live.n, live.width, layout.live.len(), true),
        ];
        for (what, rows, width, need, exact) in sized {
            if rows != n || width < need || (exact && width != need) {
                return Err(Error::shape(
                    what,
                    format!("{n} rows of {need} values"),
                    format!("{rows} rows of {width}"),
                ));
            }
        }
        let mut last = None;
        for &i in ids {
            if i >= n || last.is_some_and(|l| i <= l) {
                return Err(Error::invalid(format!(
                    "ids must be strictly increasing and below {n}, got {i} after {last:?}"
                )));
            }
            last = Some(i);
        }
        let k = self.term_names().len();
        if weights.len() != k {
            return Err(Error::shape(
                "weights",
                format!("{k} values"),
                weights.len().to_string(),
            ));
        }
        let d = self.state_dim();
        let t = noise.ticks_per_table;
        if t == 0 || noise.table.len() != n * t * d || noise.ticks.len() != n {
            return Err(Error::shape(
                "noise",
                format!("a ({n}, T >= 1, {d}) table and {n} ticks"),
                format!(
                    "{} values, T = {t}, {} ticks",
                    noise.table.len(),
                    noise.ticks.len()
                ),
            ));
        }
        let c = CALIBRATION_DIM * self.n_cameras();
        if noise.calibration.len() != n * c {
            return Err(Error::shape(
                "calibration",
                format!("({n}, {}, {CALIBRATION_DIM}) values", self.n_cameras()),
                noise.calibration.len().to_string(),
            ));
        }
        if let Some(&i) = ids.iter().find(|&&i| noise.ticks[i] < 0) {
            return Err(Error::invalid(format!("ticks[{i}] is negative")));
        }
        let sizes = [
            ("reward", out.reward.len(), n),
            ("weighted", out.weighted.len(), n * k),
            ("stages", out.stages.len(), n * self.stage_names().len()),
            ("success", out.success.len(), n),
            ("failed", out.failed.len(), n),
            (
                "measures",
                out.measures.len(),
                n * self.measure_names().len(),
            ),
            ("state", out.state.len(), n * d),
            ("wrench", out.wrench.len(), n * 6 * self.arms.len()),
        ];
        for (what, got, want) in sizes {
            if got != want {
                return Err(Error::shape(
                    what,
                    format!("{want} values"),
                    got.to_string(),
                ));
            }
        }
        Ok(n)
    }

    /// One tick of the environments `input.ids`: see the module docs. `eq` is `eq_active`
    /// as `f64`.
    pub fn tick(
        &self,
        input: &TickInputs,
        eq: &mut RowsMut,
        live: &mut RowsMut,
        out: TickOutputs,
    ) -> Result<()> {
        let n = self.check(input, eq, live, &out)?;
        let TickInputs {
            sim,
            params,
            ids,
            update,
            weights,
            noise,
        } = *input;
        let (s, k, m, d) = (
            self.stage_names().len(),
            weights.len(),
            self.measure_names().len(),
            self.state_dim(),
        );
        let a6 = 6 * self.arms.len();
        let c6 = CALIBRATION_DIM * self.n_cameras();
        for &i in ids {
            let row = Row {
                qpos: sim.qpos.row(i),
                qvel: sim.qvel.row(i),
                xpos: sim.xpos.row(i),
                xmat: sim.xmat.row(i),
                site_xpos: sim.site_xpos.row(i),
                geom_xpos: sim.geom_xpos.row(i),
                geom_xmat: sim.geom_xmat.row(i),
                sensordata: sim.sensordata.row(i),
                cam_xpos: sim.cam_xpos.row(i),
                cam_xmat: sim.cam_xmat.row(i),
            };
            let p = params.row(i);
            let l = live.row(i);
            if update {
                self.hooks.update(&row, eq.row(i), p, l);
            }
            let (mut terms, mut stages) = ([0.0; MAX_TERMS], [false; MAX_TERMS]);
            let mut verdict = Verdict {
                stages: &mut stages[..s],
                terms: &mut terms[..k],
                measures: &mut out.measures[i * m..][..m],
                success: false,
                failed: false,
            };
            self.hooks.evaluate(&row, p, l, &mut verdict);
            out.success[i] = verdict.success;
            out.failed[i] = verdict.failed;
            let mut reward = 0.0;
            for (j, (t, w)) in terms[..k].iter().zip(weights).enumerate() {
                let weighted = t * w;
                out.weighted[j * n + i] = weighted;
                reward += weighted;
            }
            out.reward[i] = reward;
            for (j, &flag) in stages[..s].iter().enumerate() {
                out.stages[j * n + i] = flag;
            }
            let state = &mut out.state[i * d..][..d];
            self.hooks
                .task_state(&row, p, l, &mut state[..self.hooks.state_dim()]);
            self.view.fill_hands(&row, state);
            let t = noise.ticks[i] as usize % noise.ticks_per_table;
            let jitter = &noise.table[(i * noise.ticks_per_table + t) * d..][..d];
            let surface_z = if self.view.has_surface() {
                self.hooks.surface_z(&row, p, l)
            } else {
                0.0
            };
            let calibration = &noise.calibration[i * c6..][..c6];
            self.view.apply(&row, calibration, jitter, surface_z, state);
            for (a, arm) in self.arms.iter().enumerate() {
                tcp_wrench(&row, arm, &mut out.wrench[i * a6 + 6 * a..][..6]);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
