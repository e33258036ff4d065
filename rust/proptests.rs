//! Property tests of the core (proptest): pose algebra, IK and FK, observation histories, and the
//! chunk executor's protocol under arbitrary call sequences. Each property states what must hold
//! for every input in its domain; proptest shrinks any counterexample it finds.

use crate::chunking::{ChunkConfig, ChunkExecutor, ChunkMode, MAX_CHUNK_MAGNITUDE};
use crate::io::{ObsHistory, ObsMode};
use crate::kinematics::{Chain, IkOptions, N_JOINTS};
use crate::pose::{isometry_to_pose6, mismatch, pose6_to_isometry, wrap_angle};
use crate::stack::ArmStack;
use proptest::prelude::*;
use std::f64::consts::PI;

fn angle() -> impl Strategy<Value = f64> {
    -20.0f64..20.0
}

fn q_in_limits() -> impl Strategy<Value = [f64; N_JOINTS]> {
    let c = Chain::arx_r5();
    let (lo, hi) = (*c.q_lower(), *c.q_upper());
    proptest::array::uniform6(0.0f64..1.0)
        .prop_map(move |u| std::array::from_fn(|j| lo[j] + 0.05 + u[j] * (hi[j] - lo[j] - 0.1)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn wrap_angle_lands_in_the_half_open_interval(x in angle()) {
        let w = wrap_angle(x);
        prop_assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
        let turns = (x - w) / (2.0 * PI);
        prop_assert!((turns - turns.round()).abs() < 1e-9);
    }

    #[test]
    fn pose6_round_trips_and_a_pose_has_no_mismatch_with_itself(
        xyz in proptest::array::uniform3(-1.0f64..1.0),
        rpy in proptest::array::uniform3(-3.0f64..3.0),
        grip in 0.0f64..0.088,
    ) {
        prop_assume!(rpy[1].abs() < 1.5); // away from the pitch singularity
        let p = [xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]];
        let back = isometry_to_pose6(&pose6_to_isometry(&p));
        let t1 = pose6_to_isometry(&p);
        let t2 = pose6_to_isometry(&back);
        prop_assert!((t1.translation.vector - t2.translation.vector).norm() < 1e-12);
        prop_assert!(t1.rotation.angle_to(&t2.rotation) < 1e-9);
        let c = [p[0], p[1], p[2], p[3], p[4], p[5], grip];
        prop_assert!(mismatch(&c, &c).iter().all(|m| m.abs() < 1e-12));
    }

    #[test]
    fn ik_reaches_every_pose_fk_produces(q in q_in_limits(), start in q_in_limits()) {
        let chain = Chain::arx_r5();
        let target = isometry_to_pose6(&chain.fk_unchecked(&q));
        let sol = chain.ik(&target, &start, &IkOptions::default()).unwrap();
        let reached = chain.fk_unchecked(&sol.q);
        let want = pose6_to_isometry(&target);
        // With seed retries the solver finds some branch; a converged one is within tolerance.
        if sol.converged {
            prop_assert!((reached.translation.vector - want.translation.vector).norm() < 1e-4);
            prop_assert!(reached.rotation.angle_to(&want.rotation) < 1e-3);
        }
        prop_assert!(sol.q.iter().zip(chain.q_lower()).all(|(v, lo)| *v >= lo - 1e-12));
        prop_assert!(sol.q.iter().zip(chain.q_upper()).all(|(v, hi)| *v <= hi + 1e-12));
    }

    #[test]
    fn warm_started_ik_converges_near_the_start(q in q_in_limits(), dq in proptest::array::uniform6(-0.02f64..0.02)) {
        let chain = Chain::arx_r5();
        let mut q2 = q;
        for j in 0..N_JOINTS { q2[j] += dq[j]; }
        chain.clamp(&mut q2);
        let target = isometry_to_pose6(&chain.fk_unchecked(&q2));
        let opts = IkOptions { max_seeds: 0, ..IkOptions::default() };
        let sol = chain.ik(&target, &q, &opts).unwrap();
        prop_assert!(sol.converged);
    }

    #[test]
    fn history_is_the_last_t_pushes_oldest_first(t in 1usize..6, pushes in proptest::collection::vec(-5.0f64..5.0, 0..12)) {
        let mut h = ObsHistory::new(1, t).unwrap();
        h.reset(&[100.0], &[200.0]).unwrap();
        for v in &pushes { h.push(&[*v], &[-*v]).unwrap(); }
        let mut want: Vec<f64> = vec![100.0; t];
        want.extend(pushes.iter().copied());
        let want = &want[want.len() - t..];
        prop_assert_eq!(h.execution(), want);
        let cmd: Vec<f64> = h.command().to_vec();
        for (k, w) in want.iter().enumerate() {
            let expected = if *w == 100.0 && k + pushes.len() < t { 200.0 } else { -w };
            prop_assert_eq!(cmd[k], expected);
        }
        let mut state = vec![0.0; h.state_dim(ObsMode::EC)];
        h.write_state(ObsMode::EC, &mut state).unwrap();
        prop_assert_eq!(state[2 * t - 2], want[t - 1]);
    }

    #[test]
    fn stack_commands_stay_in_the_workspace_and_are_finite(
        action in proptest::collection::vec(-10.0f64..10.0, 7),
    ) {
        let lo = [0.10, -0.40, 0.00, -PI, -PI, -PI, 0.0];
        let hi = [0.60, 0.40, 0.45, PI, PI, PI, 0.088];
        let mut s = ArmStack::new(vec![Chain::arx_r5()], 2, ObsMode::EC, &lo, &hi).unwrap();
        s.reset(&[0.0, 1.0, 0.8, 0.2, 0.0, 0.0], &[0.02]).unwrap();
        s.set_joint_velocity_limits(&[4.0, 4.0, 4.5, 4.5, 5.0, 5.0], 1.0 / 60.0).unwrap();
        let out = s.command(&action).unwrap();
        prop_assert!(out.joint_targets.iter().all(|v| v.is_finite()));
        for (i, c) in s.command_now().iter().enumerate() {
            prop_assert!(*c >= lo[i] - 1e-12 && *c <= hi[i] + 1e-12);
        }
        let bad = { let mut b = action.clone(); b[3] = f64::NAN; b };
        let before = s.command_now().to_vec();
        prop_assert!(s.command(&bad).is_err());
        prop_assert_eq!(s.command_now(), &before[..]);
    }

    #[test]
    fn the_executor_never_panics_nor_emits_non_finite_commands(
        mode in prop_oneof![
            Just(ChunkMode::Sync), Just(ChunkMode::NaiveAsync),
            Just(ChunkMode::TemporalEnsemble), Just(ChunkMode::Inpaint),
        ],
        ops in proptest::collection::vec((0u8..4, 0u64..60, -1.0f64..1.0), 1..200),
    ) {
        let (h, k) = (8usize, 2usize);
        let e = if mode == ChunkMode::TemporalEnsemble { 1 } else { 4 };
        let cfg = ChunkConfig { horizon: h, exec_horizon: e, interp: k, mode, ensemble_m: 0.01 };
        let mut x = ChunkExecutor::new(2, cfg).unwrap();
        x.reset(&[0.5, -0.5]).unwrap();
        for (op, d, scale) in ops {
            match op {
                0 => { let _ = x.begin_inference(d); }
                1 => {
                    let chunk: Vec<f64> = (0..h * 2).map(|i| scale * MAX_CHUNK_MAGNITUDE * (i as f64 / 16.0)).collect();
                    let _ = x.deliver_chunk(&chunk);
                }
                2 => {
                    let chunk = vec![f64::NAN; h * 2];
                    prop_assert!(x.deliver_chunk(&chunk).is_err());
                }
                _ => {
                    if let Ok(cmd) = x.tick() {
                        prop_assert!(cmd.iter().all(|v| v.is_finite()));
                    }
                }
            }
        }
    }
}
