//! Bindings of the action-chunk executor and the inference latency model: `ChunkExecutor`,
//! `LatencyModel`, `latency_to_ticks` (semantics in `rust/chunking.rs`, `rust/latency.rs`
//! and the stub file).

use super::{fmt_shape, new_array2, non_negative, CoreError, F64Input};
use crate::chunking::{ChunkConfig, ChunkExecutor as RsChunkExecutor, ChunkMode};
use crate::error::Error;
use crate::latency::{seconds_to_ticks, LatencyDist, LatencyModel as RsLatencyModel};
use numpy::PyArray1;
use pyo3::exceptions::PyOverflowError;
use pyo3::prelude::*;

/// What `ChunkExecutor.begin_inference` hands the policy, by name (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "InferencePrefix", frozen, get_all)]
pub struct InferencePrefix {
    /// The committed prefix (H, D), the current command past it.
    prefix: Py<PyAny>,
    /// 1 on the committed rows, 0 after (H,).
    mask: Py<PyAny>,
}

/// Executes action chunks under inference latency (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "ChunkExecutor")]
pub struct ChunkExecutor {
    inner: RsChunkExecutor,
}

/// A seed argument: any Python int in `0 .. 2**64`; out of range is a CoreError (a ValueError)
/// naming the range, not PyO3's OverflowError.
struct Seed(u64);

impl FromPyObject<'_, '_> for Seed {
    type Error = PyErr;

    fn extract(obj: Borrowed<'_, '_, PyAny>) -> Result<Self, Self::Error> {
        match obj.extract::<u64>() {
            Ok(v) => Ok(Seed(v)),
            Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => Err(CoreError::new_err(
                format!("seed: must be an integer in [0, 2**64), got {}", &*obj),
            )),
            Err(e) => Err(e),
        }
    }
}

fn latency_arg(v: i64) -> PyResult<u64> {
    u64::try_from(v)
        .map_err(|_| Error::invalid(format!("latency_ticks: must be non-negative, got {v}")).into())
}

#[pymethods]
impl ChunkExecutor {
    #[new]
    #[pyo3(signature = (dim, horizon=30, exec_horizon=None, interp=3, mode="inpaint", ensemble_m=0.01))]
    fn new(
        dim: i64,
        horizon: i64,
        exec_horizon: Option<i64>,
        interp: i64,
        mode: &str,
        ensemble_m: f64,
    ) -> PyResult<Self> {
        let mode = ChunkMode::parse(mode)?;
        let exec_horizon = match exec_horizon {
            Some(e) => non_negative("exec_horizon", e)?,
            None if mode == ChunkMode::TemporalEnsemble => 1,
            None => 15,
        };
        let cfg = ChunkConfig {
            horizon: non_negative("horizon", horizon)?,
            exec_horizon,
            interp: non_negative("interp", interp)?,
            mode,
            ensemble_m,
        };
        Ok(ChunkExecutor {
            inner: RsChunkExecutor::new(non_negative("dim", dim)?, cfg)?,
        })
    }

    /// Start an episode holding `initial_command` (D,).
    fn reset(&mut self, initial_command: &Bound<'_, PyAny>) -> PyResult<()> {
        let inp = F64Input::new(initial_command, "initial_command")?;
        self.inner
            .reset(inp.vector("initial_command")?)
            .map_err(Into::into)
    }

    /// True at the ticks where a new inference starts.
    fn needs_inference(&self) -> bool {
        self.inner.needs_inference()
    }

    /// Start the due inference; an `InferencePrefix` (prefix (H, D), mask (H,)).
    fn begin_inference(&mut self, py: Python<'_>, latency_ticks: i64) -> PyResult<InferencePrefix> {
        let (h, d) = (self.inner.config().horizon, self.inner.dim());
        let (prefix, mask) = self.inner.begin_inference(latency_arg(latency_ticks)?)?;
        Ok(InferencePrefix {
            prefix: new_array2(py, h, d, prefix)?.into_any().unbind(),
            mask: PyArray1::from_slice(py, mask).into_any().unbind(),
        })
    }

    /// Deliver the chunk (H, D) of the oldest inference awaiting one.
    fn deliver_chunk(&mut self, chunk: &Bound<'_, PyAny>) -> PyResult<()> {
        let inp = F64Input::new(chunk, "chunk")?;
        let (h, d) = (self.inner.config().horizon, self.inner.dim());
        if inp.shape() != [h, d] {
            return Err(Error::shape(
                "chunk",
                format!("shape ({h}, {d}) (horizon x dim)"),
                format!("shape {}", fmt_shape(inp.shape())),
            )
            .into());
        }
        self.inner.deliver_chunk(inp.values()).map_err(Into::into)
    }

    /// The command (D,) to send at this control tick.
    fn tick<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let c = self.inner.tick()?;
        Ok(PyArray1::from_slice(py, c))
    }

    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    #[getter]
    fn horizon(&self) -> usize {
        self.inner.config().horizon
    }

    #[getter]
    fn exec_horizon(&self) -> usize {
        self.inner.config().exec_horizon
    }

    #[getter]
    fn interp(&self) -> usize {
        self.inner.config().interp
    }

    #[getter]
    fn mode(&self) -> &'static str {
        self.inner.config().mode.as_str()
    }

    #[getter]
    fn ensemble_m(&self) -> f64 {
        self.inner.config().ensemble_m
    }

    #[getter]
    fn max_latency_ticks(&self) -> Option<u64> {
        self.inner.max_latency_ticks()
    }

    #[getter]
    fn now(&self) -> u64 {
        self.inner.now()
    }

    #[getter]
    fn n_inferences(&self) -> u64 {
        self.inner.n_inferences()
    }

    #[getter]
    fn awaiting_chunk(&self) -> bool {
        self.inner.awaiting_chunk()
    }

    #[getter]
    fn last_command<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.last_command())
    }

    fn __repr__(&self) -> String {
        let c = self.inner.config();
        format!(
            "ChunkExecutor(dim={}, horizon={}, exec_horizon={}, interp={}, mode={:?}, \
             ensemble_m={})",
            self.inner.dim(),
            c.horizon,
            c.exec_horizon,
            c.interp,
            c.mode.as_str(),
            c.ensemble_m
        )
    }
}

/// Per-inference latency in seconds, fixed or seeded random (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "LatencyModel")]
#[derive(Clone)]
pub struct LatencyModel {
    inner: RsLatencyModel,
}

impl LatencyModel {
    fn make(dist: LatencyDist, seed: u64) -> PyResult<Self> {
        Ok(LatencyModel {
            inner: RsLatencyModel::new(dist, seed)?,
        })
    }
}

#[pymethods]
impl LatencyModel {
    /// Always `seconds`.
    #[staticmethod]
    #[pyo3(signature = (seconds, seed=Seed(0)))]
    fn fixed(seconds: f64, seed: Seed) -> PyResult<Self> {
        Self::make(LatencyDist::Fixed(seconds), seed.0)
    }

    /// Uniform on [lo, hi).
    #[staticmethod]
    #[pyo3(signature = (lo, hi, seed=Seed(0)))]
    fn uniform(lo: f64, hi: f64, seed: Seed) -> PyResult<Self> {
        Self::make(LatencyDist::Uniform { lo, hi }, seed.0)
    }

    /// Gaussian clipped into [lo, hi].
    #[staticmethod]
    #[pyo3(signature = (mean, std, lo, hi, seed=Seed(0)))]
    fn normal(mean: f64, std: f64, lo: f64, hi: f64, seed: Seed) -> PyResult<Self> {
        Self::make(LatencyDist::Normal { mean, std, lo, hi }, seed.0)
    }

    /// median * exp(sigma * z) clipped into [lo, hi].
    #[staticmethod]
    #[pyo3(signature = (median, sigma, lo, hi, seed=Seed(0)))]
    fn lognormal(median: f64, sigma: f64, lo: f64, hi: f64, seed: Seed) -> PyResult<Self> {
        Self::make(
            LatencyDist::LogNormal {
                median,
                sigma,
                lo,
                hi,
            },
            seed.0,
        )
    }

    /// The next latency (s).
    fn sample(&mut self) -> f64 {
        self.inner.sample()
    }

    /// The next latency in control ticks of `dt` seconds (ceil).
    fn sample_ticks(&mut self, dt: f64) -> PyResult<u64> {
        self.inner.sample_ticks(dt).map_err(Into::into)
    }

    /// Restart the generator from `seed`.
    fn reseed(&mut self, seed: Seed) {
        self.inner.reseed(seed.0);
    }

    /// An independent copy (same distribution, seed and generator state).
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.dist().kind()
    }

    #[getter]
    fn params(&self) -> Vec<f64> {
        self.inner.dist().params()
    }

    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed()
    }

    fn __repr__(&self) -> String {
        let names: &[&str] = match self.inner.dist() {
            LatencyDist::Fixed(_) => &["seconds"],
            LatencyDist::Uniform { .. } => &["lo", "hi"],
            LatencyDist::Normal { .. } => &["mean", "std", "lo", "hi"],
            LatencyDist::LogNormal { .. } => &["median", "sigma", "lo", "hi"],
        };
        let args = names
            .iter()
            .zip(self.inner.dist().params())
            .map(|(n, v)| format!("{n}={v}"))
            .collect::<Vec<_>>()
            .join(", ");
        format!(
            "LatencyModel.{}({args}, seed={})",
            self.inner.dist().kind(),
            self.inner.seed()
        )
    }
}

/// Latency in seconds to control ticks of `dt` seconds: ceil, exact multiples kept.
#[pyfunction]
fn latency_to_ticks(seconds: f64, dt: f64) -> PyResult<u64> {
    seconds_to_ticks(seconds, dt).map_err(Into::into)
}

/// Adds this file's classes and functions to the module.
pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ChunkExecutor>()?;
    m.add_class::<InferencePrefix>()?;
    m.add_class::<LatencyModel>()?;
    m.add_function(wrap_pyfunction!(latency_to_ticks, m)?)?;
    Ok(())
}
