//! Two-prong plug insertion, clear and blind (`ec2c_gym.tasks.plug`).
//!
//! Params: `socket_yaw`, `yaw_cs` (its cosine and sine), `blind_error` (PlugBlind's hole error,
//! 3), `hole_xyz` (the two holes' tops, 2 x 3), `hole_centre` (3). Live: `tip_height` (the lowest
//! prong tip above the faceplate, m). Measurements: `depth_0`, `depth_1`, each prong tip's depth
//! below its hole's top (0 outside the hole; the better of the two prong-to-hole pairings).

use super::grip::Grip;
use super::{closeness, dist, flag, Config, Fields, Hooks, Kind, Layout, Needs, Row, Verdict};
use crate::error::Result;

/// Scales (m) of the reach and align terms' closeness.
const REACH_SCALE_M: f64 = 0.1;
const ALIGN_SCALE_M: f64 = 0.02;
/// Lift (m) of the plug above its rest height, both fingers on it, that counts as grasped.
const GRASPED_LIFT_M: f64 = 0.01;
/// The prongs count as aligned over the holes within this height (m) above the faceplate.
const ALIGN_HEIGHT_M: f64 = 0.005;
/// The alignment target: the prong tips' centre this far (m) above the holes' centre.
const ALIGN_ABOVE_M: f64 = 0.002;

pub(super) struct Plug {
    plug_qpos: usize,
    plug_body: usize,
    tips: [usize; 2],
    grip: Grip,
    blind: bool,
    blind_radius: f64,
    rest_z: f64,
    hole_half_width: f64,
    insert_depth: f64,
    grasp_offset: f64,
    lift_full: f64,
    layout: Layout,
    p: Offsets,
    tip_height: usize,
}

struct Offsets {
    socket_yaw: usize,
    yaw_cs: usize,
    blind_error: usize,
    hole_xyz: usize,
    hole_centre: usize,
}

impl Plug {
    pub(super) fn new(c: &mut Config) -> Result<Plug> {
        let mut params = Fields::default();
        let p = Offsets {
            socket_yaw: params.add("socket_yaw", 1, Kind::Float),
            yaw_cs: params.add("yaw_cs", 2, Kind::Float),
            blind_error: params.add("blind_error", 3, Kind::Float),
            hole_xyz: params.add("hole_xyz", 6, Kind::Float),
            hole_centre: params.add("hole_centre", 3, Kind::Float),
        };
        let mut live = Fields::default();
        let tip_height = live.add("tip_height", 1, Kind::Float);
        Ok(Plug {
            plug_qpos: c.id("plug_qpos")?,
            plug_body: c.id("plug_body")?,
            tips: c.id_pair("tips")?,
            grip: Grip::new(c)?,
            blind: c.float("blind")? != 0.0,
            blind_radius: c.float("blind_radius")?,
            rest_z: c.float("rest_z")?,
            hole_half_width: c.float("hole_half_width")?,
            insert_depth: c.float("insert_depth")?,
            grasp_offset: c.float("grasp_offset")?,
            lift_full: c.float("lift_full")?,
            layout: Layout { params, live },
            p,
            tip_height,
        })
    }

    fn holes(&self, params: &[f64]) -> [[f64; 3]; 2] {
        let h = &params[self.p.hole_xyz..];
        [[h[0], h[1], h[2]], [h[3], h[4], h[5]]]
    }

    /// Depth of each tip below its hole's top, judged in the socket's frame (the square holes
    /// turn with its yaw); the plug is symmetric, so the better pairing wins.
    fn depths(&self, tips: [[f64; 3]; 2], holes: [[f64; 3]; 2], params: &[f64]) -> [f64; 2] {
        let (c, s) = (params[self.p.yaw_cs], params[self.p.yaw_cs + 1]);
        let w = self.hole_half_width;
        let depth = |t: [f64; 3], h: [f64; 3]| {
            let (dx, dy) = (t[0] - h[0], t[1] - h[1]);
            let inside = (c * dx + s * dy).abs() < w && (c * dy - s * dx).abs() < w;
            if inside {
                h[2] - t[2]
            } else {
                0.0
            }
        };
        let mut best = [0.0_f64, 0.0];
        for (h0, h1) in [(holes[0], holes[1]), (holes[1], holes[0])] {
            let d = [depth(tips[0], h0), depth(tips[1], h1)];
            if d[0].min(d[1]) > best[0].min(best[1]) {
                best = d;
            }
        }
        best
    }
}

impl Hooks for Plug {
    fn stage_names(&self) -> &'static [&'static str] {
        &["grasped", "aligned", "inserted"]
    }
    fn term_names(&self) -> &'static [&'static str] {
        &["reach", "grasp", "lift", "align", "insert", "success"]
    }
    fn measure_names(&self) -> &'static [&'static str] {
        &["depth_0", "depth_1"]
    }
    fn state_dim(&self) -> usize {
        11
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn needs(&self) -> Needs {
        let mut n = Needs::default();
        n.qpos(self.plug_qpos, 7);
        n.body(self.plug_body);
        n.site(self.tips[0]);
        n.site(self.tips[1]);
        self.grip.needs(&mut n);
        n
    }

    fn update(&self, row: &Row, _: &mut [f64], params: &[f64], live: &mut [f64]) {
        // PlugBlind's task state depends on how close the plug is to the faceplate.
        let (a, b) = (row.site(self.tips[0]), row.site(self.tips[1]));
        live[self.tip_height] = a[2].min(b[2]) - params[self.p.hole_xyz + 2];
    }

    fn evaluate(&self, row: &Row, params: &[f64], _: &[f64], out: &mut Verdict) {
        let touching = self.grip.touching(row);
        let plug = row.body(self.plug_body);
        let grasped = touching && plug[2] > self.rest_z + GRASPED_LIFT_M;
        let tips = [row.site(self.tips[0]), row.site(self.tips[1])];
        let holes = self.holes(params);
        let depths = self.depths(tips, holes, params);
        let depth = depths[0].min(depths[1]);
        let inserted = depth >= self.insert_depth;
        // Prong-tip centre relative to the hole centre, a little above the faceplate.
        let dx = 0.5 * (tips[0][0] + tips[1][0] - holes[0][0] - holes[1][0]);
        let dy = 0.5 * (tips[0][1] + tips[1][1] - holes[0][1] - holes[1][1]);
        let dz = 0.5 * (tips[0][2] + tips[1][2] - holes[0][2] - holes[1][2]) - ALIGN_ABOVE_M;
        let height = tips[0][2].max(tips[1][2]) - holes[0][2];
        let aligned = inserted || (dx.hypot(dy) < self.hole_half_width && height < ALIGN_HEIGHT_M);
        let tcp = self.grip.tcp(row);
        let held = flag(touching && self.grip.around(row));
        let above = [plug[0], plug[1], plug[2] + self.grasp_offset];
        out.terms.copy_from_slice(&[
            closeness(dist(tcp, above), REACH_SCALE_M),
            held,
            held * ((plug[2] - self.rest_z).max(0.0) / self.lift_full).min(1.0),
            held * closeness((dx * dx + dy * dy + dz * dz).sqrt(), ALIGN_SCALE_M),
            (depth.max(0.0) / self.insert_depth).min(1.0),
            flag(inserted),
        ]);
        out.stages
            .copy_from_slice(&[grasped || inserted, aligned, inserted]);
        out.measures.copy_from_slice(&depths);
        out.success = inserted;
    }

    fn task_state(&self, row: &Row, params: &[f64], live: &[f64], state: &mut [f64]) {
        state[..7].copy_from_slice(&row.qpos[self.plug_qpos..self.plug_qpos + 7]);
        let error = self.blind && live[self.tip_height] < self.blind_radius;
        for j in 0..3 {
            let hole = params[self.p.hole_centre + j];
            state[7 + j] = if error {
                hole + params[self.p.blind_error + j]
            } else {
                hole
            };
        }
        state[10] = params[self.p.socket_yaw];
    }
}
