//! The task-space stack over `N` environments at once, for the vector env.
//!
//! A [`StackBatch`] holds one [`ArmStack`] per environment, all built from one template (same
//! chains, workspace, IK options, observation mode and history length). Per control tick the
//! vector env makes two calls, each over all environments:
//!
//! * [`StackBatch::command_into`] with the actions as a row-major `(N, 7 n_arms)` block. Every
//!   row is validated first (shape, finite values, every environment reset); an error names the
//!   environment and changes nothing in any environment. Then each row is clipped and solved
//!   exactly as [`ArmStack::command_into`] does, writing `(N, 6 n_arms)` joint targets,
//!   `(N, n_arms)` gripper targets and one `clipped` / `ik_converged` flag per environment.
//! * [`StackBatch::observe_qpos_into`] with the simulators' positions as a row-major
//!   `(N, nq)` block (MuJoCo batch's `qpos`), read through each stack's qpos layout.
//!
//! Results are read with [`StackBatch::write_outputs`] into caller buffers of `(N, ...)` shape,
//! in the layout a single stack reports. Environment `i` of a batch behaves bit for bit like a
//! single [`ArmStack`] given row `i` of every input, so the vector env equals `N` single envs.
//! Nothing allocates after construction.

use crate::error::{check_len, Error, Result};
use crate::kinematics::N_JOINTS;
use crate::stack::{ArmStack, POSE_DIM};

/// One [`ArmStack`] per environment.
#[derive(Debug, Clone)]
pub struct StackBatch {
    stacks: Vec<ArmStack>,
}

/// Output buffers of [`StackBatch::write_outputs`], each row-major with `N` rows.
pub struct BatchOutputs<'a> {
    /// `(N, 7 n_arms)` newest execution.
    pub execution_now: &'a mut [f64],
    /// `(N, 7 n_arms)` newest command.
    pub command_now: &'a mut [f64],
    /// `(N, 7 n_arms)` mismatch.
    pub mismatch: &'a mut [f64],
    /// `(N, T_obs, 7 n_arms)` execution windows.
    pub execution: &'a mut [f64],
    /// `(N, T_obs, 7 n_arms)` command windows.
    pub command: &'a mut [f64],
    /// `(N, state_dim)` flattened states.
    pub state: &'a mut [f64],
}

impl StackBatch {
    /// `n >= 1` copies of `template` (its current state included).
    pub fn new(template: &ArmStack, n: usize) -> Result<StackBatch> {
        if n == 0 {
            return Err(Error::invalid("n: a batch needs at least one environment"));
        }
        Ok(StackBatch {
            stacks: vec![template.clone(); n],
        })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.stacks.len()
    }

    /// Always false: a batch has at least one environment.
    pub fn is_empty(&self) -> bool {
        self.stacks.is_empty()
    }

    /// The template's shape: arms, history length, state length.
    pub fn first(&self) -> &ArmStack {
        &self.stacks[0]
    }

    fn index(&self, i: usize) -> Result<usize> {
        if i < self.stacks.len() {
            Ok(i)
        } else {
            Err(Error::invalid(format!(
                "env index {i} out of range for a batch of {}",
                self.stacks.len()
            )))
        }
    }

    /// Environment `i`'s stack.
    pub fn get(&self, i: usize) -> Result<&ArmStack> {
        Ok(&self.stacks[self.index(i)?])
    }

    /// Replaces environment `i`'s stack (it must have the batch's arms, mode and history).
    pub fn set(&mut self, i: usize, stack: ArmStack) -> Result<()> {
        let i = self.index(i)?;
        let t = self.first();
        if stack.n_arms() != t.n_arms() || stack.mode() != t.mode() || stack.t_obs() != t.t_obs() {
            return Err(Error::invalid(
                "stack: arms, obs_mode and obs_history must match the batch's",
            ));
        }
        self.stacks[i] = stack;
        Ok(())
    }

    /// Starts environment `i`'s episode (see [`ArmStack::reset`]).
    pub fn reset(&mut self, i: usize, q: &[f64], grip: &[f64]) -> Result<()> {
        let i = self.index(i)?;
        self.stacks[i].reset(q, grip)
    }

    fn env_error(i: usize, e: Error) -> Error {
        Error::invalid(format!("env {i}: {e}"))
    }

    /// Applies one command row per environment (see the module doc). On error nothing changes.
    pub fn command_into(
        &mut self,
        actions: &[f64],
        joint_targets: &mut [f64],
        gripper_targets: &mut [f64],
        clipped: &mut [bool],
        ik_converged: &mut [bool],
    ) -> Result<()> {
        let n = self.len();
        let arms = self.first().n_arms();
        let dim = POSE_DIM * arms;
        check_len("actions", actions, n * dim, "")?;
        check_len("joint_targets", joint_targets, n * N_JOINTS * arms, "")?;
        check_len("gripper_targets", gripper_targets, n * arms, "")?;
        if clipped.len() != n || ik_converged.len() != n {
            return Err(Error::invalid(
                "clipped, ik_converged: one flag per environment",
            ));
        }
        for (i, (stack, row)) in self
            .stacks
            .iter()
            .zip(actions.chunks_exact(dim))
            .enumerate()
        {
            stack
                .check_command(row)
                .map_err(|e| Self::env_error(i, e))?;
        }
        let rows = self
            .stacks
            .iter_mut()
            .zip(actions.chunks_exact(dim))
            .zip(joint_targets.chunks_exact_mut(N_JOINTS * arms))
            .zip(gripper_targets.chunks_exact_mut(arms));
        for (i, (((stack, row), jt), gt)) in rows.enumerate() {
            let st = stack
                .command_into(row, jt, gt)
                .map_err(|e| Self::env_error(i, e))?;
            clipped[i] = st.clipped;
            ik_converged[i] = st.ik_converged;
        }
        Ok(())
    }

    /// Records every environment's measurement from its row of `qpos` (`(N, nq)`), with its
    /// row of the encoders' `noise` (`(N, 6 n_arms)`, if given) added to the arm joints.
    pub fn observe_qpos_into(&mut self, qpos: &[f64], noise: Option<&[f64]>) -> Result<()> {
        let n = self.len();
        if qpos.is_empty() || !qpos.len().is_multiple_of(n) {
            return Err(Error::shape(
                "qpos",
                format!("{n} rows of equal length"),
                qpos.len().to_string(),
            ));
        }
        let nq = qpos.len() / n;
        let nj = N_JOINTS * self.first().n_arms();
        if let Some(noise) = noise {
            check_len(
                "noise",
                noise,
                n * nj,
                "one row of 6 values per arm per environment",
            )?;
        }
        let noise_row = |i: usize| noise.map(|v| &v[i * nj..(i + 1) * nj]);
        for (i, (stack, row)) in self.stacks.iter().zip(qpos.chunks_exact(nq)).enumerate() {
            if !stack.is_reset() {
                return Err(Self::env_error(
                    i,
                    Error::invalid("observe: call reset first"),
                ));
            }
            stack
                .check_qpos(row, noise_row(i))
                .map_err(|e| Self::env_error(i, e))?;
        }
        for (i, (stack, row)) in self
            .stacks
            .iter_mut()
            .zip(qpos.chunks_exact(nq))
            .enumerate()
        {
            stack
                .observe_qpos_into(row, noise_row(i))
                .map_err(|e| Self::env_error(i, e))?;
        }
        Ok(())
    }

    /// Writes every environment's current outputs into `out` (see [`BatchOutputs`]).
    pub fn write_outputs(&self, out: BatchOutputs<'_>) -> Result<()> {
        let n = self.len();
        let first = self.first();
        let dim = POSE_DIM * first.n_arms();
        let win = dim * first.t_obs();
        let sd = first.state_dim();
        check_len("execution_now", out.execution_now, n * dim, "")?;
        check_len("command_now", out.command_now, n * dim, "")?;
        check_len("mismatch", out.mismatch, n * dim, "")?;
        check_len("execution", out.execution, n * win, "")?;
        check_len("command", out.command, n * win, "")?;
        check_len("state", out.state, n * sd, "")?;
        for (i, s) in self.stacks.iter().enumerate() {
            out.execution_now[i * dim..(i + 1) * dim].copy_from_slice(s.execution_now());
            out.command_now[i * dim..(i + 1) * dim].copy_from_slice(s.command_now());
            out.mismatch[i * dim..(i + 1) * dim].copy_from_slice(s.mismatch_now());
            let h = s.history();
            out.execution[i * win..(i + 1) * win].copy_from_slice(h.execution());
            out.command[i * win..(i + 1) * win].copy_from_slice(h.command());
            s.write_state(&mut out.state[i * sd..(i + 1) * sd])?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ObsMode;
    use crate::kinematics::Chain;

    fn template() -> ArmStack {
        let lo = [0.10, -0.40, 0.00, -3.2, -3.2, -3.2, 0.0];
        let hi = [0.60, 0.40, 0.45, 3.2, 3.2, 3.2, 0.088];
        let mut s = ArmStack::new(vec![Chain::arx_r5()], 2, ObsMode::EC, &lo, &hi).unwrap();
        s.set_qpos_layout(&[0, 1, 2, 3, 4, 5], &[6, 7]).unwrap();
        s
    }

    const HOME: [f64; 8] = [0.0, 1.0, 0.8, 0.2, 0.0, 0.0, 0.01, 0.01];

    fn outputs(b: &StackBatch) -> Vec<Vec<f64>> {
        let n = b.len();
        let (dim, sd) = (7, b.first().state_dim());
        let mut v = vec![vec![0.0; n * dim], vec![0.0; n * dim], vec![0.0; n * dim]];
        v.push(vec![0.0; n * dim * 2]);
        v.push(vec![0.0; n * dim * 2]);
        v.push(vec![0.0; n * sd]);
        let [a, b2, c, d, e, f] = &mut v[..] else {
            unreachable!()
        };
        b.write_outputs(BatchOutputs {
            execution_now: a,
            command_now: b2,
            mismatch: c,
            execution: d,
            command: e,
            state: f,
        })
        .unwrap();
        v
    }

    #[test]
    fn rows_equal_single_stacks_and_bad_rows_change_nothing() {
        let mut batch = StackBatch::new(&template(), 3).unwrap();
        let mut singles = vec![template(); 3];
        for (i, single) in singles.iter_mut().enumerate() {
            batch.reset(i, &HOME[..6], &[0.02]).unwrap();
            single.reset(&HOME[..6], &[0.02]).unwrap();
        }
        let home = singles[0].command_now().to_vec();
        let mut actions = Vec::new();
        for i in 0..3 {
            let mut a = home.clone();
            a[0] += 0.01 * i as f64;
            a[2] += 1.0 * (i == 2) as i32 as f64; // env 2 is clipped
            actions.extend(a);
        }
        let (mut jt, mut gt) = (vec![0.0; 18], vec![0.0; 3]);
        let (mut cl, mut ok) = (vec![false; 3], vec![false; 3]);
        batch
            .command_into(&actions, &mut jt, &mut gt, &mut cl, &mut ok)
            .unwrap();
        assert_eq!(cl, vec![false, false, true]);
        for (i, s) in singles.iter_mut().enumerate() {
            let out = s.command(&actions[7 * i..7 * i + 7]).unwrap();
            assert_eq!(&jt[6 * i..6 * i + 6], &out.joint_targets[..]);
        }
        let qpos: Vec<f64> = (0..3).flat_map(|_| HOME).collect();
        batch.observe_qpos_into(&qpos, None).unwrap();
        for s in singles.iter_mut() {
            s.observe_qpos_into(&HOME, None).unwrap();
        }
        let out = outputs(&batch);
        for (i, s) in singles.iter().enumerate() {
            assert_eq!(&out[2][7 * i..7 * i + 7], s.mismatch_now());
            assert_eq!(&out[0][7 * i..7 * i + 7], s.execution_now());
        }
        // A non-finite value in env 1 is reported with its index; env 0 is left alone.
        let before = batch.get(0).unwrap().command_now().to_vec();
        let mut bad = actions.clone();
        bad[0] += 0.05;
        bad[7 + 3] = f64::NAN;
        let err = batch
            .command_into(&bad, &mut jt, &mut gt, &mut cl, &mut ok)
            .unwrap_err();
        assert!(err.to_string().contains("env 1"), "{err}");
        assert_eq!(batch.get(0).unwrap().command_now(), &before[..]);
    }

    #[test]
    fn validates_sizes_and_indices() {
        assert!(StackBatch::new(&template(), 0).is_err());
        let mut batch = StackBatch::new(&template(), 2).unwrap();
        assert!(batch.reset(2, &HOME[..6], &[0.02]).is_err());
        assert!(batch.observe_qpos_into(&HOME, None).is_err()); // not reset
        batch.reset(0, &HOME[..6], &[0.02]).unwrap();
        let (mut jt, mut gt) = (vec![0.0; 12], vec![0.0; 2]);
        let (mut cl, mut ok) = (vec![false; 2], vec![false; 2]);
        let a = vec![0.3; 14];
        let err = batch
            .command_into(&a, &mut jt, &mut gt, &mut cl, &mut ok)
            .unwrap_err();
        assert!(err.to_string().contains("env 1"), "{err}");
        assert!(batch
            .command_into(&a[..7], &mut jt, &mut gt, &mut cl, &mut ok)
            .is_err());
    }
}
