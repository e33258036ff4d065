//! Bindings of the task-space robot stack: `ArmKinematics`, `ArmStack`, `pose_mismatch`,
//! `apply_pose_delta`, `pose_delta`, `wrap_angle`.

use super::{new_array2, non_negative, read_shaped, CoreError, F64Input};
use crate::error::Error;
use crate::io::ObsMode;
use crate::kinematics::{Chain, ChainSpec, IkOptions, N_JOINTS};
use crate::pose::{apply_delta, delta_between, mismatch, wrap_angle as wrap_angle_rs};
use crate::stack::{ArmStack as RsArmStack, MAX_ARMS, POSE_DIM};
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn read_rows<const C: usize>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<[[f64; C]; N_JOINTS]> {
    let v = read_shaped(obj, what, &[&[N_JOINTS, C]])?;
    Ok(std::array::from_fn(|i| {
        std::array::from_fn(|j| v[i * C + j])
    }))
}

fn read_fixed<const N: usize>(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; N]> {
    let v = read_shaped(obj, what, &[&[N]])?;
    Ok(std::array::from_fn(|i| v[i]))
}

/// What `ArmStack.command` and `ArmStackBatch.command` computed, by name (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "StackCommand", frozen, get_all)]
pub struct StackCommand {
    /// Joint targets: (6 n_arms,), or (n, 6 n_arms) for a batch.
    pub joint_targets: Py<PyAny>,
    /// Gripper targets: (n_arms,), or (n, n_arms).
    pub gripper_targets: Py<PyAny>,
    /// Whether the workspace box clipped the command: a bool, or (n,).
    pub clipped: Py<PyAny>,
    /// Whether every arm's IK converged: a bool, or (n,).
    pub ik_converged: Py<PyAny>,
}

/// What `ArmKinematics.ik` found, by name (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "IkSolution", frozen, get_all)]
pub struct IkSolution {
    /// The joints (6,), always inside the joint limits.
    q: Py<PyAny>,
    /// Whether both tolerances were met.
    converged: bool,
    /// The remaining position error (m).
    pos_err_m: f64,
    /// The remaining rotation error (rad).
    rot_err_rad: f64,
}

/// Kinematics of one 6-joint arm: FK, Jacobian and IK (see the stub file for conventions).
#[pyclass(module = "ec2c_gym._core", name = "ArmKinematics", frozen)]
#[derive(Clone)]
pub struct ArmKinematics {
    chain: Chain,
}

#[pymethods]
impl ArmKinematics {
    #[new]
    #[pyo3(signature = (joint_pos, joint_quat, joint_axis, tcp_pos, tcp_quat, q_lower, q_upper))]
    fn new(
        joint_pos: &Bound<'_, PyAny>,
        joint_quat: &Bound<'_, PyAny>,
        joint_axis: &Bound<'_, PyAny>,
        tcp_pos: &Bound<'_, PyAny>,
        tcp_quat: &Bound<'_, PyAny>,
        q_lower: &Bound<'_, PyAny>,
        q_upper: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let spec = ChainSpec {
            joint_pos: read_rows::<3>(joint_pos, "joint_pos")?,
            joint_quat: read_rows::<4>(joint_quat, "joint_quat")?,
            joint_axis: read_rows::<3>(joint_axis, "joint_axis")?,
            tcp_pos: read_fixed::<3>(tcp_pos, "tcp_pos")?,
            tcp_quat: read_fixed::<4>(tcp_quat, "tcp_quat")?,
            q_lower: read_fixed::<6>(q_lower, "q_lower")?,
            q_upper: read_fixed::<6>(q_upper, "q_upper")?,
        };
        Ok(ArmKinematics {
            chain: Chain::new(&spec)?,
        })
    }

    /// The ARX-R5 chain (README, "The robot": axes z, y, y, y, z, x; TCP (0.0866, 0, 0) in link6).
    #[staticmethod]
    fn arx_r5() -> Self {
        ArmKinematics {
            chain: Chain::arx_r5(),
        }
    }

    /// TCP pose (6,) [x, y, z, roll, pitch, yaw] in the base frame for joints q (6,).
    fn fk<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = F64Input::new(q, "q")?;
        let p = self.chain.tcp_pose6(q.vector("q")?)?;
        Ok(PyArray1::from_slice(q.arr.py(), &p))
    }

    /// TCP pose as a (4, 4) homogeneous transform in the base frame.
    fn fk_matrix<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let qi = F64Input::new(q, "q")?;
        let t = self.chain.fk(qi.vector("q")?)?.to_homogeneous();
        let data: [f64; 16] = std::array::from_fn(|k| t[(k / 4, k % 4)]);
        new_array2(q.py(), 4, 4, &data)
    }

    /// Geometric Jacobian (6, 6): rows 0-2 linear, rows 3-5 angular velocity, base frame.
    fn jacobian<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let qi = F64Input::new(q, "q")?;
        let j = self.chain.jacobian(qi.vector("q")?)?;
        let data: [f64; 36] = std::array::from_fn(|k| j[(k / 6, k % 6)]);
        new_array2(q.py(), 6, 6, &data)
    }

    /// Damped-least-squares IK for target (6,) xyz+rpy, warm-started from q_init (6,); an
    /// `IkSolution` (q, converged, pos_err_m, rot_err_rad), q always inside the joint limits.
    #[pyo3(signature = (target, q_init, tol_pos_m=1e-5, tol_rot_rad=1e-5, max_iters=100))]
    fn ik<'py>(
        &self,
        target: &Bound<'py, PyAny>,
        q_init: &Bound<'py, PyAny>,
        tol_pos_m: f64,
        tol_rot_rad: f64,
        max_iters: i64,
    ) -> PyResult<IkSolution> {
        let t = F64Input::new(target, "target")?;
        let tv = t.vector("target")?;
        if tv.len() != 6 {
            return Err(Error::shape(
                "target",
                "6 values (x, y, z, roll, pitch, yaw)",
                tv.len().to_string(),
            )
            .into());
        }
        let tv: [f64; 6] = std::array::from_fn(|i| tv[i]);
        let q0 = F64Input::new(q_init, "q_init")?;
        let opts = IkOptions {
            tol_pos_m,
            tol_rot_rad,
            max_iters: non_negative("max_iters", max_iters)?,
            ..IkOptions::default()
        };
        let s = self.chain.ik(&tv, q0.vector("q_init")?, &opts)?;
        Ok(IkSolution {
            q: PyArray1::from_slice(target.py(), &s.q).into_any().unbind(),
            converged: s.converged,
            pos_err_m: s.pos_err_m,
            rot_err_rad: s.rot_err_rad,
        })
    }

    #[getter]
    fn q_lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.chain.q_lower())
    }

    #[getter]
    fn q_upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.chain.q_upper())
    }

    fn __repr__(&self) -> String {
        format!(
            "ArmKinematics(q_lower={:?}, q_upper={:?})",
            self.chain.q_lower(),
            self.chain.q_upper()
        )
    }
}

/// The per-step task-space stack for 1 or 2 arms (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "ArmStack")]
pub struct ArmStack {
    pub(super) inner: RsArmStack,
}

#[pymethods]
impl ArmStack {
    #[new]
    #[pyo3(signature = (
        arms, obs_history, obs_mode, workspace_low, workspace_high,
        ik_tol_pos_m=1e-5, ik_tol_rot_rad=1e-5, ik_max_iters=100, ik_max_seeds=10,
        history_stride=1
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        arms: Vec<PyRef<'_, ArmKinematics>>,
        obs_history: i64,
        obs_mode: &str,
        workspace_low: &Bound<'_, PyAny>,
        workspace_high: &Bound<'_, PyAny>,
        ik_tol_pos_m: f64,
        ik_tol_rot_rad: f64,
        ik_max_iters: i64,
        ik_max_seeds: i64,
        history_stride: i64,
    ) -> PyResult<Self> {
        let n_arms = arms.len();
        if n_arms == 0 || n_arms > MAX_ARMS {
            return Err(Error::invalid(format!(
                "arms: expected 1 or {MAX_ARMS} arms, got {n_arms}"
            ))
            .into());
        }
        let mode = ObsMode::parse(obs_mode)?;
        let t_obs = non_negative("obs_history", obs_history)?;
        let shapes: [&[usize]; 2] = [&[n_arms, POSE_DIM], &[n_arms * POSE_DIM]];
        let lo = read_shaped(workspace_low, "workspace_low", &shapes)?;
        let hi = read_shaped(workspace_high, "workspace_high", &shapes)?;
        let chains = arms.iter().map(|a| a.chain.clone()).collect();
        let mut inner = RsArmStack::new(chains, t_obs, mode, &lo, &hi)?;
        inner.set_ik_options(IkOptions {
            tol_pos_m: ik_tol_pos_m,
            tol_rot_rad: ik_tol_rot_rad,
            max_iters: non_negative("ik_max_iters", ik_max_iters)?,
            max_seeds: non_negative("ik_max_seeds", ik_max_seeds)?,
            ..IkOptions::default()
        })?;
        inner.set_history_stride(non_negative("history_stride", history_stride)?)?;
        Ok(ArmStack { inner })
    }

    /// Start an episode from measured joints q (6 per arm) and gripper widths grip (1 per arm).
    fn reset(&mut self, q: &Bound<'_, PyAny>, grip: &Bound<'_, PyAny>) -> PyResult<()> {
        let qi = F64Input::new(q, "q")?;
        let gi = F64Input::new(grip, "grip")?;
        self.inner.reset(qi.vector("q")?, gi.vector("grip")?)?;
        Ok(())
    }

    /// Apply a command (7 per arm): wrap, clip, IK; a `StackCommand`.
    fn command(&mut self, action: &Bound<'_, PyAny>) -> PyResult<StackCommand> {
        let a = F64Input::new(action, "action")?;
        let n_arms = self.inner.n_arms();
        let mut jt = [0.0; N_JOINTS * MAX_ARMS];
        let mut gt = [0.0; MAX_ARMS];
        let st = self.inner.command_into(
            a.vector("action")?,
            &mut jt[..N_JOINTS * n_arms],
            &mut gt[..n_arms],
        )?;
        let py = action.py();
        Ok(StackCommand {
            joint_targets: PyArray1::from_slice(py, &jt[..N_JOINTS * n_arms])
                .into_any()
                .unbind(),
            gripper_targets: PyArray1::from_slice(py, &gt[..n_arms]).into_any().unbind(),
            clipped: st.clipped.into_pyobject(py)?.to_owned().into_any().unbind(),
            ik_converged: st
                .ik_converged
                .into_pyobject(py)?
                .to_owned()
                .into_any()
                .unbind(),
        })
    }

    /// Record measured joints and gripper widths; returns a dict of fresh arrays
    /// (execution_now, command_now, mismatch, execution, command, state).
    fn observe<'py>(
        &mut self,
        q: &Bound<'py, PyAny>,
        grip: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        {
            let qi = F64Input::new(q, "q")?;
            let gi = F64Input::new(grip, "grip")?;
            self.inner
                .observe_into(qi.vector("q")?, gi.vector("grip")?)?;
        }
        obs_dict(q.py(), &self.inner)
    }

    /// Rate-limit the joint targets: at most ``limits[j] * dt`` rad per command (``limits``
    /// in rad/s, 6 per arm).
    fn set_joint_velocity_limits(&mut self, limits: &Bound<'_, PyAny>, dt: f64) -> PyResult<()> {
        let li = F64Input::new(limits, "limits")?;
        Ok(self
            .inner
            .set_joint_velocity_limits(li.vector("limits")?, dt)?)
    }

    /// An independent copy: chains, IK warm starts, current C/E and the history window.
    fn copy(&self) -> Self {
        ArmStack {
            inner: self.inner.clone(),
        }
    }

    fn __copy__(&self) -> Self {
        self.copy()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.copy()
    }

    /// The observation of the current state (after ``reset`` or the last ``observe``), without
    /// recording anything: fresh arrays, the same layout as ``observe``.
    fn current<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if !self.inner.is_reset() {
            return Err(Error::invalid("current: call reset first").into());
        }
        obs_dict(py, &self.inner)
    }

    /// Declare where the arms' joints (6 per arm) and fingers (2 per arm) sit in ``qpos``.
    fn set_qpos_layout(&mut self, joints: Vec<usize>, fingers: Vec<usize>) -> PyResult<()> {
        Ok(self.inner.set_qpos_layout(&joints, &fingers)?)
    }

    /// The arm joints' encoder quantisation step (rad, >= 0; 0: exact readings).
    fn set_encoder_resolution(&mut self, step: f64) -> PyResult<()> {
        Ok(self.inner.set_encoder_resolution(step)?)
    }

    /// The arm joints' encoder quantisation step (rad).
    #[getter]
    fn encoder_resolution(&self) -> f64 {
        self.inner.encoder_resolution()
    }

    /// ``reset`` reading the measurement straight out of the simulator's ``qpos``, the arm
    /// joints as the encoders read them (quantised, plus ``noise``: 6 per arm, or None).
    #[pyo3(signature = (qpos, noise=None))]
    fn reset_qpos(
        &mut self,
        qpos: &Bound<'_, PyAny>,
        noise: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let qi = F64Input::new(qpos, "qpos")?;
        let ni = noise.map(|n| F64Input::new(n, "noise")).transpose()?;
        let nv = ni.as_ref().map(|n| n.vector("noise")).transpose()?;
        Ok(self.inner.reset_qpos(qi.vector("qpos")?, nv)?)
    }

    /// ``observe`` reading the measurement straight out of the simulator's ``qpos``, the arm
    /// joints as the encoders read them (quantised, plus ``noise``: 6 per arm, or None).
    #[pyo3(signature = (qpos, noise=None))]
    fn observe_qpos<'py>(
        &mut self,
        qpos: &Bound<'py, PyAny>,
        noise: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        {
            let qi = F64Input::new(qpos, "qpos")?;
            let ni = noise.map(|n| F64Input::new(n, "noise")).transpose()?;
            let nv = ni.as_ref().map(|n| n.vector("noise")).transpose()?;
            self.inner.observe_qpos_into(qi.vector("qpos")?, nv)?;
        }
        obs_dict(qpos.py(), &self.inner)
    }

    #[getter]
    fn n_arms(&self) -> usize {
        self.inner.n_arms()
    }

    #[getter]
    fn obs_history(&self) -> usize {
        self.inner.t_obs()
    }

    #[getter]
    fn obs_mode(&self) -> &'static str {
        self.inner.mode().as_str()
    }

    #[getter]
    fn history_stride(&self) -> usize {
        self.inner.history().stride()
    }

    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.state_dim()
    }

    #[getter]
    fn workspace_low<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.workspace_low())
    }

    #[getter]
    fn workspace_high<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.workspace_high())
    }

    fn __repr__(&self) -> String {
        format!(
            "ArmStack(n_arms={}, obs_history={}, obs_mode={:?})",
            self.inner.n_arms(),
            self.inner.t_obs(),
            self.inner.mode().as_str()
        )
    }
}

/// Mismatch `c ⊖ e` of two 7-D poses.
#[pyfunction]
fn pose_mismatch<'py>(
    c: &Bound<'py, PyAny>,
    e: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let ci = F64Input::new(c, "c")?;
    let ei = F64Input::new(e, "e")?;
    let mut pc = [0.0; 7];
    let mut pe = [0.0; 7];
    for (what, inp, out) in [("c", &ci, &mut pc), ("e", &ei, &mut pe)] {
        let v = inp.vector(what)?;
        crate::error::check_len(what, v, 7, "7 values (x, y, z, roll, pitch, yaw, gripper)")?;
        crate::error::check_finite(what, v)?;
        out.copy_from_slice(v);
    }
    Ok(PyArray1::from_slice(c.py(), &mismatch(&pc, &pe)))
}

/// `f` applied to every 7-value row of two inputs of one shape, `(7 k,)` or `(n, 7 k)` (named
/// `names` in errors); a new array of that shape.
fn pose_rows<'py>(
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    names: [&str; 2],
    f: fn(&[f64; 7], &[f64; 7]) -> [f64; 7],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let ai = F64Input::new(a, names[0])?;
    let bi = F64Input::new(b, names[1])?;
    let shape = ai.shape().to_vec();
    let width = shape.last().copied().unwrap_or(0);
    if shape.is_empty() || shape.len() > 2 || width == 0 || width % 7 != 0 {
        let got = format!("shape {shape:?}");
        return Err(Error::shape(names[0], "(7 k,) or (n, 7 k)", got).into());
    }
    if bi.shape() != shape.as_slice() {
        let got = format!("shape {:?}", bi.shape());
        let want = format!("the shape of {}, {shape:?}", names[0]);
        return Err(Error::shape(names[1], want, got).into());
    }
    let (av, bv) = (ai.values(), bi.values());
    crate::error::check_finite(names[0], av)?;
    crate::error::check_finite(names[1], bv)?;
    let mut out = vec![0.0; av.len()];
    for ((o, ar), br) in out
        .chunks_exact_mut(7)
        .zip(av.chunks_exact(7))
        .zip(bv.chunks_exact(7))
    {
        let x: [f64; 7] = std::array::from_fn(|i| ar[i]);
        let y: [f64; 7] = std::array::from_fn(|i| br[i]);
        o.copy_from_slice(&f(&x, &y));
    }
    PyArray1::from_vec(a.py(), out).reshape(shape)
}

/// Poses moved by relative commands (`pose::apply_delta`), row by row: `poses` and `deltas` of
/// one shape, `(7 k,)` or `(n, 7 k)`; returns a new array of that shape.
#[pyfunction]
fn apply_pose_delta<'py>(
    poses: &Bound<'py, PyAny>,
    deltas: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    pose_rows(poses, deltas, ["poses", "deltas"], apply_delta)
}

/// The relative commands that take `poses` to `targets` (`pose::delta_between`, the inverse of
/// `apply_pose_delta`), row by row; shapes as `apply_pose_delta`'s.
#[pyfunction]
fn pose_delta<'py>(
    poses: &Bound<'py, PyAny>,
    targets: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    pose_rows(poses, targets, ["poses", "targets"], delta_between)
}

/// Wraps an angle to (-pi, pi].
#[pyfunction]
fn wrap_angle(x: f64) -> PyResult<f64> {
    if !x.is_finite() {
        return Err(Error::non_finite("x").into());
    }
    Ok(wrap_angle_rs(x))
}
/// Adds this file's classes and functions to the module.
pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ArmKinematics>()?;
    m.add_class::<ArmStack>()?;
    m.add_class::<StackCommand>()?;
    m.add_class::<IkSolution>()?;
    m.add_function(wrap_pyfunction!(pose_mismatch, m)?)?;
    m.add_function(wrap_pyfunction!(apply_pose_delta, m)?)?;
    m.add_function(wrap_pyfunction!(pose_delta, m)?)?;
    m.add_function(wrap_pyfunction!(wrap_angle, m)?)?;
    Ok(())
}

/// The observation dict of the stack's current state: fresh arrays on every call.
fn obs_dict<'py>(py: Python<'py>, s: &RsArmStack) -> PyResult<Bound<'py, PyDict>> {
    let h = s.history();
    let d = PyDict::new(py);
    d.set_item(
        intern!(py, "execution_now"),
        PyArray1::from_slice(py, s.execution_now()),
    )?;
    d.set_item(
        intern!(py, "command_now"),
        PyArray1::from_slice(py, s.command_now()),
    )?;
    d.set_item(
        intern!(py, "mismatch"),
        PyArray1::from_slice(py, s.mismatch_now()),
    )?;
    d.set_item(
        intern!(py, "execution"),
        new_array2(py, h.t_obs(), h.n(), h.execution())?,
    )?;
    d.set_item(
        intern!(py, "command"),
        new_array2(py, h.t_obs(), h.n(), h.command())?,
    )?;
    let state = PyArray1::<f64>::zeros(py, s.state_dim(), false);
    {
        // SAFETY: `state` was just created here and is not visible to any other code yet.
        let out = unsafe { state.as_slice_mut() }.map_err(|e| CoreError::new_err(e.to_string()))?;
        s.write_state(out)?;
    }
    d.set_item(intern!(py, "state"), state)?;
    Ok(d)
}
