//! Unit tests of the task hooks on hand-built simulations (the Python suite runs them on the
//! real scenes and checks both drivers against each other).

use super::*;

/// A toss config over a tiny fake model: qpos = [cube 7, finger 2], bodies 0 (base) and 1
/// (cube), sites 0 (TCP), sensors: touch at 0 and 1, a contact sensor at 2..12, camera 0
/// seeing the whole task state.
fn toss_config() -> Config {
    let v = |x: &[f64]| x.to_vec();
    let kinds: Vec<f64> = "pppqqqqvvvppp".chars().map(|c| c as u32 as f64).collect();
    Config::new(
        [
            ("view_cameras", v(&[0.0])),
            ("view_slots", v(&[0.0; 13])),
            ("view_kinds", kinds),
            ("arm_tcp", v(&[0.0])),
            ("arm_base", v(&[0.0])),
            ("arm_sensor_counts", v(&[1.0])),
            ("arm_sensors", v(&[2.0])),
            ("cube_qpos", v(&[0.0])),
            ("cube_qvel", v(&[0.0])),
            ("cube_body", v(&[1.0])),
            ("touch", v(&[0.0, 1.0])),
            ("tcp", v(&[0.0])),
            ("fingers", v(&[7.0, 8.0])),
            ("cube_half", v(&[0.02])),
            ("bin_half", v(&[0.11])),
            ("floor_z", v(&[0.01])),
            ("rim_z", v(&[0.08])),
            ("rest_speed", v(&[0.05])),
            ("rest_angvel", v(&[0.5])),
            ("object_width", v(&[0.04])),
        ]
        .map(|(k, v)| (k.to_string(), v)),
    )
}

/// Two simulations' fields: the cube at `cubes[i]`, both fingers touching it, open 4 cm.
struct Fake {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    xpos: Vec<f64>,
    xmat: Vec<f64>,
    site: Vec<f64>,
    geom: Vec<f64>,
    geom_mat: Vec<f64>,
    sensors: Vec<f64>,
    cam: Vec<f64>,
    cam_mat: Vec<f64>,
}

const NQ: usize = 9;
const NSENS: usize = 12;

impl Fake {
    fn new(cubes: &[[f64; 3]]) -> Fake {
        let n = cubes.len();
        let mut f = Fake {
            qpos: vec![0.0; n * NQ],
            qvel: vec![0.0; n * 6],
            xpos: vec![0.0; n * 6],
            xmat: vec![0.0; n * 18],
            site: vec![0.0; n * 3],
            geom: vec![0.0; 0],
            geom_mat: vec![0.0; 0],
            sensors: vec![0.0; n * NSENS],
            cam: vec![0.0; n * 3],
            cam_mat: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0].repeat(n),
        };
        for (i, c) in cubes.iter().enumerate() {
            f.qpos[i * NQ..i * NQ + 3].copy_from_slice(c);
            f.qpos[i * NQ + 3] = 1.0;
            f.qpos[i * NQ + 7] = 0.02;
            f.qpos[i * NQ + 8] = 0.02;
            f.xpos[i * 6 + 3..i * 6 + 6].copy_from_slice(c);
            for b in 0..2 {
                for d in 0..3 {
                    f.xmat[i * 18 + 9 * b + 4 * d] = 1.0;
                }
            }
            f.sensors[i * NSENS] = 1.0;
            f.sensors[i * NSENS + 1] = 1.0;
        }
        f
    }

    fn sim(&self) -> Sim<'_> {
        let n = self.qvel.len() / 6;
        Sim {
            qpos: Rows::new("qpos", &self.qpos, n, NQ, NQ).unwrap(),
            qvel: Rows::new("qvel", &self.qvel, n, 6, 6).unwrap(),
            xpos: Rows::new("xpos", &self.xpos, n, 6, 6).unwrap(),
            xmat: Rows::new("xmat", &self.xmat, n, 18, 18).unwrap(),
            site_xpos: Rows::new("site", &self.site, n, 3, 3).unwrap(),
            geom_xpos: Rows::new("geom", &self.geom, n, 0, 0).unwrap(),
            geom_xmat: Rows::new("geom_mat", &self.geom_mat, n, 0, 0).unwrap(),
            sensordata: Rows::new("sensors", &self.sensors, n, NSENS, NSENS).unwrap(),
            cam_xpos: Rows::new("cam", &self.cam, n, 3, 3).unwrap(),
            cam_xmat: Rows::new("cam_mat", &self.cam_mat, n, 9, 9).unwrap(),
        }
    }
}

#[derive(Debug)]
struct Out {
    reward: Vec<f64>,
    weighted: Vec<f64>,
    stages: Vec<bool>,
    success: Vec<bool>,
    failed: Vec<bool>,
    measures: Vec<f64>,
    state: Vec<f64>,
    wrench: Vec<f64>,
}

impl Out {
    fn new(task: &Task, n: usize) -> Out {
        Out {
            reward: vec![-1.0; n],
            weighted: vec![0.0; n * task.term_names().len()],
            stages: vec![false; n * task.stage_names().len()],
            success: vec![false; n],
            failed: vec![false; n],
            measures: vec![0.0; n * task.measure_names().len()],
            state: vec![0.0; n * task.state_dim()],
            wrench: vec![0.0; n * 6 * task.n_arms()],
        }
    }

    fn outputs(&mut self) -> TickOutputs<'_> {
        TickOutputs {
            reward: &mut self.reward,
            weighted: &mut self.weighted,
            stages: &mut self.stages,
            success: &mut self.success,
            failed: &mut self.failed,
            measures: &mut self.measures,
            state: &mut self.state,
            wrench: &mut self.wrench,
        }
    }
}

fn run(task: &Task, fake: &Fake, params: &[f64], live: &mut [f64], ids: &[usize]) -> Result<Out> {
    let n = fake.qvel.len() / 6;
    run_seen(task, fake, params, live, ids, &vec![0.0; n * 6])
}

/// [`run`] with the camera's calibration errors, 6 per simulation.
fn run_seen(
    task: &Task,
    fake: &Fake,
    params: &[f64],
    live: &mut [f64],
    ids: &[usize],
    calibration: &[f64],
) -> Result<Out> {
    let n = fake.qvel.len() / 6;
    let mut out = Out::new(task, n);
    let (p, l) = (task.layout().params.len(), task.layout().live.len());
    let noise = vec![0.0; n * task.state_dim()];
    let ticks = vec![0_i64; n];
    let mut eq: Vec<f64> = Vec::new();
    let input = TickInputs {
        sim: fake.sim(),
        params: Rows::new("params", params, n, p, p)?,
        ids,
        update: true,
        weights: &[1.0, 1.0, 1.0, 1.0, 1.0],
        noise: Noise {
            table: &noise,
            ticks_per_table: 1,
            ticks: &ticks,
            calibration,
        },
    };
    task.tick(
        &input,
        &mut RowsMut::new("eq", &mut eq, n, 0, 0)?,
        &mut RowsMut::new("live", live, n, l, l)?,
        out.outputs(),
    )?;
    Ok(out)
}

#[test]
fn config_rejects_missing_unknown_and_fractional_entries() {
    let mut c = toss_config();
    c.values.remove("rim_z");
    let e = Task::new("toss", c).unwrap_err().to_string();
    assert!(e.contains("rim_z"), "{e}");
    let mut c = toss_config();
    c.values.insert("rimz".into(), vec![0.08]);
    let e = Task::new("toss", c).unwrap_err().to_string();
    assert!(e.contains("unknown key \"rimz\""), "{e}");
    let mut c = toss_config();
    c.values.insert("cube_body".into(), vec![1.5]);
    assert!(Task::new("toss", c).is_err());
    assert!(Task::new("tossing", toss_config()).is_err());
}

#[test]
fn toss_sticky_grasp_and_landing() {
    let task = Task::new("toss", toss_config()).unwrap();
    // Env 0: cube lifted between the fingers; env 1: cube resting inside the bin at (0.9, 0),
    // thrown earlier (grasped), not lifted now.
    let fake = Fake::new(&[[0.3, 0.0, 0.1], [0.9, 0.0, 0.03]]);
    let params = [0.9, 0.0, 0.9, 0.0];
    let mut live = [0.0, 1.0];
    let out = run(&task, &fake, &params, &mut live, &[0, 1]).unwrap();
    assert_eq!(live, [1.0, 1.0]); // env 0 grasped now, env 1's grasp is sticky
                                  // Stage-major: stage j of env i at j * 2 + i.
    let env = |i: usize| (0..4).map(|j| out.stages[j * 2 + i]).collect::<Vec<_>>();
    assert_eq!(env(0), [true, false, true, false]);
    // Env 1: not held now, in the bin, resting, and grasped before: landed.
    assert_eq!(env(1), [false, true, true, true]);
    assert!(out.success[1] && !out.success[0]);
    let sum: f64 = (0..5).map(|k| out.weighted[k * 2 + 1]).sum();
    assert_eq!(out.reward[1], sum);
    // The task state: cube pose, velocity, bin centre and floor.
    assert_eq!(&out.state[13 + 10..13 + 13], &[0.9, 0.0, 0.01]);
}

#[test]
fn only_the_given_ids_are_touched() {
    let task = Task::new("toss", toss_config()).unwrap();
    let fake = Fake::new(&[[0.3, 0.0, 0.1], [0.3, 0.0, 0.1]]);
    let params = [0.9, 0.0, 0.9, 0.0];
    let mut live = [0.0, 0.0];
    let out = run(&task, &fake, &params, &mut live, &[1]).unwrap();
    assert_eq!(live, [0.0, 1.0]);
    assert_eq!(out.reward[0], -1.0);
}

#[test]
fn bad_input_is_rejected_before_anything_is_written() {
    let task = Task::new("toss", toss_config()).unwrap();
    let fake = Fake::new(&[[0.3, 0.0, 0.1], [0.3, 0.0, 0.1]]);
    let mut live = [0.0, 0.0];
    // Ids not increasing.
    assert!(run(&task, &fake, &[0.9, 0.0, 0.9, 0.0], &mut live, &[1, 0]).is_err());
    // An id out of range.
    assert!(run(&task, &fake, &[0.9, 0.0, 0.9, 0.0], &mut live, &[0, 2]).is_err());
    // Params of the wrong width.
    let e = run(&task, &fake, &[0.9, 0.0, 0.9], &mut live, &[0]).unwrap_err();
    assert!(e.to_string().contains("params"), "{e}");
    assert_eq!(live, [0.0, 0.0]);
    // A model too small for the ids the task reads (the cube body beyond xpos).
    let small = Fake::new(&[[0.3, 0.0, 0.1]]);
    let short = small.xpos[..3].to_vec();
    let n = 1;
    let mut out = Out::new(&task, n);
    let noise = vec![0.0; 13];
    let mut eq: Vec<f64> = Vec::new();
    let mut l1 = [0.0];
    let mut sim = small.sim();
    sim.xpos = Rows::new("xpos", &short, 1, 3, 3).unwrap();
    let input = TickInputs {
        sim,
        params: Rows::new("params", &[0.9, 0.0], n, 2, 2).unwrap(),
        ids: &[0],
        update: true,
        weights: &[1.0; 5],
        noise: Noise {
            table: &noise,
            ticks_per_table: 1,
            ticks: &[0],
            calibration: &[0.0; 6],
        },
    };
    let e = task
        .tick(
            &input,
            &mut RowsMut::new("eq", &mut eq, n, 0, 0).unwrap(),
            &mut RowsMut::new("live", &mut l1, n, 1, 1).unwrap(),
            out.outputs(),
        )
        .unwrap_err();
    assert!(e.to_string().contains("xpos"), "{e}");
    assert_eq!(l1, [0.0]);
}

#[test]
fn the_wrench_is_negated_and_turned_into_a_rotated_base_frame() {
    let task = Task::new("toss", toss_config()).unwrap();
    let mut fake = Fake::new(&[[0.3, 0.0, 0.1]]);
    // The gripper pushes +x on the world with 2 N at the TCP: the wrench reads -2 N along x.
    fake.sensors[2..12].copy_from_slice(&[1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mut live = [0.0];
    let out = run(&task, &fake, &[0.9, 0.0], &mut live, &[0]).unwrap();
    assert_eq!(&out.wrench, &[-2.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    // The base turned 90 degrees about z: world -x is the base's +y.
    fake.xmat[..9].copy_from_slice(&[0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let out = run(&task, &fake, &[0.9, 0.0], &mut live, &[0]).unwrap();
    assert_eq!(&out.wrench, &[0.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
}

#[test]
fn numpy_sum_matches_numpy_pairwise_order() {
    use super::wipe::numpy_sum;
    let v: Vec<f64> = (0..20).map(|i| 0.1 * i as f64).collect();
    // Eight partial sums over indices 0..16, pairwise, then 16..20 one by one.
    let mut r = [0.0; 8];
    for (i, x) in v[..16].iter().enumerate() {
        r[i % 8] += x;
    }
    let mut want = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for x in &v[16..] {
        want += x;
    }
    assert_eq!(numpy_sum(&v), want);
    assert_eq!(numpy_sum(&v[..5]), v[..5].iter().fold(0.0, |s, x| s + x));
}

#[test]
fn layouts_are_contiguous() {
    let task = Task::new("toss", toss_config()).unwrap();
    for fields in [&task.layout().params, &task.layout().live] {
        let mut next = 0;
        for f in fields.fields() {
            assert_eq!(f.offset, next);
            next += f.len;
        }
        assert_eq!(next, fields.len());
    }
}

#[test]
fn the_camera_error_moves_every_point_it_sees_together_and_is_checked() {
    let task = Task::new("toss", toss_config()).unwrap();
    assert_eq!(task.n_cameras(), 1);
    let fake = Fake::new(&[[0.3, 0.0, 0.1], [0.3, 0.0, 0.1]]);
    let params = [0.9, 0.0, 0.9, 0.0];
    let mut live = [0.0, 0.0];
    let exact = run(&task, &fake, &params, &mut live, &[0, 1]).unwrap();
    // Environment 1's camera believes itself 3 mm along x: the cube and the bin move 3 mm,
    // its velocity and orientation not at all; environment 0 stays exact.
    let shift = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.003, 0.0, 0.0];
    let seen = run_seen(&task, &fake, &params, &mut live, &[0, 1], &shift).unwrap();
    assert_eq!(seen.state[..13], exact.state[..13]);
    let moved: Vec<f64> = (0..13)
        .map(|k| seen.state[13 + k] - exact.state[13 + k])
        .collect();
    for (k, d) in moved.iter().enumerate() {
        let want = if k == 0 || k == 10 { 0.003 } else { 0.0 };
        assert!((d - want).abs() < 1e-15, "entry {k}: {moved:?}");
    }
    let e = run_seen(&task, &fake, &params, &mut live, &[0], &[0.0; 6]).unwrap_err();
    assert!(e.to_string().contains("calibration"), "{e}");
}

#[test]
fn the_view_is_part_of_the_config() {
    let mut c = toss_config();
    c.values.remove("view_kinds");
    let e = Task::new("toss", c).unwrap_err().to_string();
    assert!(e.contains("view_kinds"), "{e}");
    let mut c = toss_config();
    c.values.insert("view_slots".into(), vec![0.0; 12]);
    let e = Task::new("toss", c).unwrap_err().to_string();
    assert!(e.contains("view_slots"), "{e}");
}

/// The toss config with a hand group for its one arm after the task's 13 entries.
fn toss_with_hand() -> Config {
    let mut c = toss_config();
    let kinds: Vec<f64> = "pppqqqqvvvppphhh"
        .chars()
        .map(|c| c as u32 as f64)
        .collect();
    c.values.insert("view_kinds".into(), kinds);
    c.values.insert("view_slots".into(), vec![0.0; 16]);
    c
}

#[test]
fn a_hand_group_is_the_tcp_moved_by_the_same_camera_error_as_the_objects() {
    let task = Task::new("toss", toss_with_hand()).unwrap();
    assert_eq!(task.state_dim(), 16);
    let mut fake = Fake::new(&[[0.3, 0.0, 0.1]]);
    fake.site.copy_from_slice(&[0.25, 0.05, 0.2]);
    let params = [0.9, 0.0, 0.9, 0.0];
    let mut live = [0.0];
    let exact = run(&task, &fake, &params, &mut live, &[0]).unwrap();
    assert_eq!(exact.state[13..], [0.25, 0.05, 0.2]);
    // A 3 mm shift and a 0.01 rad turn about z (the camera at the origin, axes the world's).
    let error = [0.0, 0.0, 0.01, 0.003, 0.0, 0.0];
    let seen = run_seen(&task, &fake, &params, &mut live, &[0], &error).unwrap();
    let cube: Vec<f64> = (0..3).map(|k| seen.state[k] - exact.state[k]).collect();
    let hand: Vec<f64> = (0..3)
        .map(|k| seen.state[13 + k] - exact.state[13 + k])
        .collect();
    // Each moves by dt + ω × p: the difference is ω × (cube − hand), 0.5 mm here.
    let want = [0.003 - 0.01 * 0.05, 0.01 * 0.25, 0.0];
    for (h, w) in hand.iter().zip(want) {
        assert!((h - w).abs() < 1e-15, "{hand:?}");
    }
    let relative = [cube[0] - hand[0], cube[1] - hand[1], cube[2] - hand[2]];
    let turned = [0.01 * 0.05, 0.01 * 0.05, 0.0];
    for (r, w) in relative.iter().zip(turned) {
        assert!((r - w).abs() < 1e-15, "{relative:?}");
    }
}

#[test]
fn hand_groups_come_last_one_per_arm_per_camera() {
    let mut c = toss_with_hand();
    let kinds: Vec<f64> = "hhhpppqqqqvvvppp"
        .chars()
        .map(|c| c as u32 as f64)
        .collect();
    c.values.insert("view_kinds".into(), kinds);
    let e = Task::new("toss", c).unwrap_err().to_string();
    assert!(e.contains("hand groups (h) follow"), "{e}");
    let mut c = toss_with_hand();
    let kinds: Vec<f64> = "pppqqqqvvvppphhhhhh"
        .chars()
        .map(|c| c as u32 as f64)
        .collect();
    c.values.insert("view_kinds".into(), kinds);
    c.values.insert("view_slots".into(), vec![0.0; 19]);
    let e = Task::new("toss", c).unwrap_err().to_string();
    assert!(e.contains("1 arms"), "{e}");
    let mut c = toss_with_hand();
    let kinds: Vec<f64> = "pppqqqqvvvppp".chars().map(|c| c as u32 as f64).collect();
    c.values.insert("view_kinds".into(), kinds[..10].to_vec());
    c.values.insert("view_slots".into(), vec![0.0; 10]);
    let e = Task::new("toss", c).unwrap_err().to_string();
    assert!(e.contains("13 entries"), "{e}");
}
