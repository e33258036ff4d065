//! Bindings of [`crate::batch::StackBatch`]: `ArmStackBatch`, the vector env's robot stack.

use super::arm::{ArmStack, StackCommand};
use super::{non_negative, CoreError, F64Input};
use crate::batch::{BatchOutputs, StackBatch as RsStackBatch};
use crate::error::Error;
use crate::kinematics::N_JOINTS;
use crate::stack::POSE_DIM;
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One task-space stack per environment, stepped in one call (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "ArmStackBatch")]
pub struct ArmStackBatch {
    inner: RsStackBatch,
}

fn zeros<'py>(py: Python<'py>, shape: &[usize]) -> Bound<'py, PyArrayDyn<f64>> {
    PyArrayDyn::<f64>::zeros(py, shape, false)
}

// The arrays passed here were just created by this module and are not visible to Python yet,
// so the mutable view aliases nothing.
#[allow(clippy::mut_from_ref)]
fn slice_mut<'a>(a: &'a Bound<'_, PyArrayDyn<f64>>) -> PyResult<&'a mut [f64]> {
    // SAFETY: see above: a fresh, unshared array.
    unsafe { a.as_slice_mut() }.map_err(|e| CoreError::new_err(e.to_string()))
}

impl ArmStackBatch {
    fn rows(&self, what: &str, inp: &F64Input<'_>, cols: usize) -> PyResult<()> {
        let n = self.inner.len();
        let ok = match inp.shape() {
            [r, c] => *r == n && (cols == 0 || *c == cols),
            _ => false,
        };
        if ok {
            return Ok(());
        }
        let want = if cols == 0 {
            format!("shape ({n}, nq)")
        } else {
            format!("shape ({n}, {cols})")
        };
        Err(Error::shape(what, want, format!("shape {:?}", inp.shape())).into())
    }
}

#[pymethods]
impl ArmStackBatch {
    /// ``n`` copies of ``template`` (an ArmStack with its qpos layout set).
    #[new]
    fn new(template: PyRef<'_, ArmStack>, n: i64) -> PyResult<Self> {
        let n = non_negative("n", n)?;
        Ok(ArmStackBatch {
            inner: RsStackBatch::new(&template.inner, n)?,
        })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    #[getter]
    fn n_arms(&self) -> usize {
        self.inner.first().n_arms()
    }

    #[getter]
    fn obs_history(&self) -> usize {
        self.inner.first().t_obs()
    }

    #[getter]
    fn obs_mode(&self) -> &'static str {
        self.inner.first().mode().as_str()
    }

    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.first().state_dim()
    }

    /// Start environment ``i``'s episode from its measured joints and gripper widths.
    fn reset(&mut self, i: i64, q: &Bound<'_, PyAny>, grip: &Bound<'_, PyAny>) -> PyResult<()> {
        let i = non_negative("i", i)?;
        let qi = F64Input::new(q, "q")?;
        let gi = F64Input::new(grip, "grip")?;
        Ok(self.inner.reset(i, qi.vector("q")?, gi.vector("grip")?)?)
    }

    /// A copy of environment ``i``'s stack.
    fn get(&self, i: i64) -> PyResult<ArmStack> {
        let i = non_negative("i", i)?;
        Ok(ArmStack {
            inner: self.inner.get(i)?.clone(),
        })
    }

    /// Replace environment ``i``'s stack with a copy of ``stack``.
    fn set(&mut self, i: i64, stack: PyRef<'_, ArmStack>) -> PyResult<()> {
        let i = non_negative("i", i)?;
        Ok(self.inner.set(i, stack.inner.clone())?)
    }

    /// Commands ``(n, 7 n_arms)`` -> a `StackCommand` of joint targets ``(n, 6 n_arms)``,
    /// gripper targets ``(n, n_arms)``, clipped ``(n,)`` and ik_converged ``(n,)``.
    fn command(&mut self, actions: &Bound<'_, PyAny>) -> PyResult<StackCommand> {
        let py = actions.py();
        let (n, arms) = (self.inner.len(), self.n_arms());
        let inp = F64Input::new(actions, "actions")?;
        self.rows("actions", &inp, POSE_DIM * arms)?;
        let jt = zeros(py, &[n, N_JOINTS * arms]);
        let gt = zeros(py, &[n, arms]);
        let mut clipped = vec![false; n];
        let mut ok = vec![false; n];
        self.inner.command_into(
            inp.values(),
            slice_mut(&jt)?,
            slice_mut(&gt)?,
            &mut clipped,
            &mut ok,
        )?;
        Ok(StackCommand {
            joint_targets: jt.into_any().unbind(),
            gripper_targets: gt.into_any().unbind(),
            clipped: PyArray1::from_vec(py, clipped).into_any().unbind(),
            ik_converged: PyArray1::from_vec(py, ok).into_any().unbind(),
        })
    }

    /// Record every environment's measurement from ``qpos`` ``(n, nq)``, the arm joints as the
    /// encoders read them (quantised, plus ``noise`` ``(n, 6 n_arms)``, or None); returns the
    /// batched observation (the keys of ``ArmStack.observe``, each with a leading ``n`` axis).
    #[pyo3(signature = (qpos, noise=None))]
    fn observe_qpos<'py>(
        &mut self,
        qpos: &Bound<'py, PyAny>,
        noise: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        {
            let inp = F64Input::new(qpos, "qpos")?;
            self.rows("qpos", &inp, 0)?;
            let ni = noise.map(|n| F64Input::new(n, "noise")).transpose()?;
            if let Some(n) = &ni {
                self.rows("noise", n, N_JOINTS * self.inner.first().n_arms())?;
            }
            self.inner
                .observe_qpos_into(inp.values(), ni.as_ref().map(|n| n.values()))?;
        }
        self.current(qpos.py())
    }

    /// The batched observation of the current state, recording nothing.
    fn current<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.len();
        let first = self.inner.first();
        let (dim, t) = (POSE_DIM * first.n_arms(), first.t_obs());
        let arrays = [
            zeros(py, &[n, dim]),
            zeros(py, &[n, dim]),
            zeros(py, &[n, dim]),
            zeros(py, &[n, t, dim]),
            zeros(py, &[n, t, dim]),
            zeros(py, &[n, first.state_dim()]),
        ];
        self.inner.write_outputs(BatchOutputs {
            execution_now: slice_mut(&arrays[0])?,
            command_now: slice_mut(&arrays[1])?,
            mismatch: slice_mut(&arrays[2])?,
            execution: slice_mut(&arrays[3])?,
            command: slice_mut(&arrays[4])?,
            state: slice_mut(&arrays[5])?,
        })?;
        let d = PyDict::new(py);
        let keys = [
            intern!(py, "execution_now"),
            intern!(py, "command_now"),
            intern!(py, "mismatch"),
            intern!(py, "execution"),
            intern!(py, "command"),
            intern!(py, "state"),
        ];
        for (k, a) in keys.into_iter().zip(arrays) {
            d.set_item(k, a)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "ArmStackBatch(n={}, n_arms={}, obs_history={}, obs_mode='{}')",
            self.inner.len(),
            self.n_arms(),
            self.obs_history(),
            self.obs_mode()
        )
    }
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ArmStackBatch>()?;
    Ok(())
}
