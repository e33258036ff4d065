//! Bindings of [`crate::tasks::Task`]: `TaskHooks`, the compiled task hooks both envs drive.

use super::{non_negative, CoreError};
use crate::error::Error;
use crate::tasks::{
    Config, Fields, Noise, Rows, RowsMut, Sim, Task, TickInputs, TickOutputs, CALIBRATION_DIM,
};
use numpy::{
    PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadonlyArrayDyn,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// The MjData fields `tick` reads, in the order it takes them.
const FIELDS: [&str; 10] = [
    "qpos",
    "qvel",
    "xpos",
    "xmat",
    "site_xpos",
    "geom_xpos",
    "geom_xmat",
    "sensordata",
    "cam_xpos",
    "cam_xmat",
];

/// What one `TaskHooks.tick` computed, by name (see the stub file). Rows outside `ids` are 0.
#[pyclass(module = "ec2c_gym._core", name = "TickResult", frozen, get_all)]
pub struct TickResult {
    /// The weighted reward (N,).
    reward: Py<PyAny>,
    /// The weighted reward terms, term-major (K, N).
    weighted: Py<PyAny>,
    /// The stage flags, stage-major (S, N).
    stages: Py<PyAny>,
    /// Success (N,).
    success: Py<PyAny>,
    /// Failure (N,).
    failed: Py<PyAny>,
    /// The task's measures (N, M).
    measures: Py<PyAny>,
    /// The task state as its cameras see it this tick (N, D).
    state: Py<PyAny>,
    /// The TCP wrench of every arm in its base frame (N, 6 n_arms).
    wrench: Py<PyAny>,
}

/// One task's compiled hooks (see the stub file).
#[pyclass(module = "ec2c_gym._core", name = "TaskHooks", frozen)]
pub struct TaskHooks {
    inner: Task,
    /// The config it was built from, for pickling.
    config: Vec<(String, Vec<f64>)>,
}

/// A readonly float64 array seen as N rows: (n, stride, width) in elements.
struct Strided<'py> {
    arr: PyReadonlyArrayDyn<'py, f64>,
    n: usize,
    stride: usize,
    width: usize,
}

impl<'py> Strided<'py> {
    /// `obj` with a leading row axis (`leading`), or a 1-D array as one row (`!leading`).
    fn new(obj: &Bound<'py, PyAny>, what: &str, leading: bool) -> PyResult<Self> {
        let arr = obj
            .cast::<PyArrayDyn<f64>>()
            .map_err(|_| {
                pyo3::exceptions::PyTypeError::new_err(format!("{what}: must be a float64 array"))
            })?
            .try_readonly()
            .map_err(|e| CoreError::new_err(format!("{what}: {e}")))?;
        let (n, stride, width) = layout(arr.shape(), arr.strides(), what, leading)?;
        Ok(Strided {
            arr,
            n,
            stride,
            width,
        })
    }

    fn values(&self) -> &[f64] {
        let span = if self.n == 0 {
            0
        } else {
            (self.n - 1) * self.stride + self.width
        };
        // SAFETY: the readonly borrow is held for as long as the slice lives; `layout` checked
        // that the array's elements lie in `span` values from its first one (positive strides).
        unsafe { std::slice::from_raw_parts(self.arr.data(), span) }
    }

    fn rows(&self, what: &str) -> PyResult<Rows<'_>> {
        Ok(Rows::new(
            what,
            self.values(),
            self.n,
            self.stride,
            self.width,
        )?)
    }
}

/// Rows, row stride and row width (elements) of an array whose rows are C-contiguous.
fn layout(
    shape: &[usize],
    strides: &[isize],
    what: &str,
    leading: bool,
) -> PyResult<(usize, usize, usize)> {
    let item = std::mem::size_of::<f64>() as isize;
    if !leading {
        if shape.len() != 1 || (shape[0] > 1 && strides[0] != item) {
            return Err(Error::shape(what, "a contiguous 1-D array", format!("{shape:?}")).into());
        }
        return Ok((1, shape[0], shape[0]));
    }
    if shape.is_empty() {
        return Err(Error::shape(what, "an array with a leading row axis", "a scalar").into());
    }
    let width: usize = shape[1..].iter().product();
    if width == 0 {
        // Empty rows (a task whose view names no camera): numpy gives them zero strides.
        return Ok((shape[0], 0, 0));
    }
    let mut expect = item;
    for d in (1..shape.len()).rev() {
        if shape[d] > 1 && strides[d] != expect {
            return Err(Error::invalid(format!("{what}: each row must be C-contiguous")).into());
        }
        expect *= shape[d] as isize;
    }
    let stride = if shape[0] > 1 && width > 0 {
        if strides[0] <= 0 || strides[0] % item != 0 || (strides[0] / item) < width as isize {
            return Err(Error::invalid(format!("{what}: rows must not overlap")).into());
        }
        (strides[0] / item) as usize
    } else {
        width
    };
    Ok((shape[0], stride, width))
}

fn fields_dict<'py>(py: Python<'py>, fields: &Fields) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for f in fields.fields() {
        out.append((f.name, f.offset, f.len, f.kind.letter().to_string()))?;
    }
    Ok(out)
}

/// `eq_active` of N simulations as f64 (copied: a batch's bool or float views share memory
/// with the fields `tick` reads, and MjData's is bool), and written back where it changed.
fn read_eq(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<(Vec<f64>, usize)> {
    let np = obj.py().import("numpy")?;
    let arr = np.getattr("asarray")?.call1((obj, "float64"))?;
    let arr = arr.cast_into::<PyArrayDyn<f64>>()?;
    let ro = arr.readonly();
    let shape = ro.shape().to_vec();
    if shape.len() != 2 || shape[0] != n {
        return Err(Error::shape(
            "eq_active",
            format!("shape ({n}, neq)"),
            format!("{shape:?}"),
        )
        .into());
    }
    Ok((ro.as_array().iter().copied().collect(), shape[1]))
}

/// `__reduce__`'s answer: the class and its constructor's arguments.
type Reduced<'py> = (Bound<'py, PyAny>, (String, Bound<'py, PyDict>));

#[pymethods]
impl TaskHooks {
    /// The hooks of task ``kind`` from ``config`` (names to numbers or sequences of numbers).
    #[new]
    fn new(kind: &str, config: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut values = Vec::with_capacity(config.len());
        for (k, v) in config.iter() {
            let key: String = k.extract()?;
            let vals: Vec<f64> = match v.extract::<f64>() {
                Ok(x) => vec![x],
                Err(_) => v.extract::<Vec<f64>>().map_err(|_| {
                    pyo3::exceptions::PyTypeError::new_err(format!(
                        "task config {key:?}: expected a number or a sequence of numbers"
                    ))
                })?,
            };
            values.push((key, vals));
        }
        Ok(TaskHooks {
            inner: Task::new(kind, Config::new(values.clone()))?,
            config: values,
        })
    }

    /// Pickling rebuilds the hooks from their kind and config.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let py = slf.py();
        let me = slf.get();
        let config = PyDict::new(py);
        for (k, v) in &me.config {
            config.set_item(k, v.clone())?;
        }
        Ok((
            slf.get_type().into_any(),
            (me.inner.kind().to_string(), config),
        ))
    }

    /// The MjData fields `tick` reads, in the order it takes them.
    #[classattr]
    #[pyo3(name = "FIELDS")]
    fn fields() -> Vec<&'static str> {
        FIELDS.to_vec()
    }

    /// The task kinds the hooks know (the registry's tasks and the test fixture).
    #[classattr]
    #[pyo3(name = "KINDS")]
    fn kinds() -> Vec<&'static str> {
        crate::tasks::KINDS.to_vec()
    }

    #[getter]
    fn kind(&self) -> &str {
        self.inner.kind()
    }
    #[getter]
    fn stage_names(&self) -> Vec<&'static str> {
        self.inner.stage_names().to_vec()
    }
    #[getter]
    fn term_names(&self) -> Vec<&'static str> {
        self.inner.term_names().to_vec()
    }
    #[getter]
    fn measure_names(&self) -> Vec<&'static str> {
        self.inner.measure_names().to_vec()
    }
    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.state_dim()
    }
    #[getter]
    fn n_arms(&self) -> usize {
        self.inner.n_arms()
    }
    #[getter]
    fn n_cameras(&self) -> usize {
        self.inner.n_cameras()
    }

    /// ``{"params": [...], "live": [...]}``, each field ``(name, offset, len, kind)``.
    fn layout<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        let layout = self.inner.layout();
        out.set_item("params", fields_dict(py, &layout.params)?)?;
        out.set_item("live", fields_dict(py, &layout.live)?)?;
        Ok(out)
    }

    /// One tick of environments ``ids`` (all when None); see the stub file.
    #[pyo3(signature = (
        fields, eq_active, params, live, *, ids, update, weights, noise, ticks, calibration
    ))]
    #[allow(clippy::too_many_arguments)]
    fn tick<'py>(
        &self,
        py: Python<'py>,
        fields: &Bound<'py, PyTuple>,
        eq_active: &Bound<'py, PyAny>,
        params: &Bound<'py, PyAny>,
        live: &Bound<'py, PyAny>,
        ids: Option<PyReadonlyArray1<'py, i64>>,
        update: bool,
        weights: Vec<f64>,
        noise: &Bound<'py, PyAny>,
        ticks: PyReadonlyArray1<'py, i64>,
        calibration: &Bound<'py, PyAny>,
    ) -> PyResult<TickResult> {
        if fields.len() != FIELDS.len() {
            return Err(Error::shape(
                "fields",
                format!("{} arrays {FIELDS:?}", FIELDS.len()),
                fields.len().to_string(),
            )
            .into());
        }
        let arrays = FIELDS
            .iter()
            .enumerate()
            .map(|(j, what)| Strided::new(&fields.get_item(j)?, what, true))
            .collect::<PyResult<Vec<_>>>()?;
        let n = arrays[0].n;
        let rows = arrays
            .iter()
            .zip(FIELDS)
            .map(|(a, what)| a.rows(what))
            .collect::<PyResult<Vec<_>>>()?;
        let sim = Sim {
            qpos: rows[0],
            qvel: rows[1],
            xpos: rows[2],
            xmat: rows[3],
            site_xpos: rows[4],
            geom_xpos: rows[5],
            geom_xmat: rows[6],
            sensordata: rows[7],
            cam_xpos: rows[8],
            cam_xmat: rows[9],
        };
        let single = n == 1;
        let p = Strided::new(params, "params", !single || params_is_2d(params))?;
        let live_arr = live
            .cast::<PyArrayDyn<f64>>()
            .map_err(|_| pyo3::exceptions::PyTypeError::new_err("live: must be a float64 array"))?;
        let mut live_rw = live_arr
            .try_readwrite()
            .map_err(|e| CoreError::new_err(format!("live: {e}")))?;
        let (ln, lstride, lwidth) = layout(
            live_rw.shape(),
            live_rw.strides(),
            "live",
            !single || live_rw.shape().len() == 2,
        )?;
        let live_slice = live_rw
            .as_slice_mut()
            .map_err(|_| CoreError::new_err("live: must be C-contiguous"))?;
        let mut live_rows = RowsMut::new("live", live_slice, ln, lstride, lwidth)?;
        let (mut eq, neq) = if self.inner.needs().eq_active > 0 {
            read_eq(eq_active, n)?
        } else {
            (Vec::new(), 0)
        };
        let eq_before = eq.clone();
        let mut eq_rows = RowsMut::new("eq_active", &mut eq, n, neq, neq)?;
        let noise_arr = Strided::new(noise, "noise", true)?;
        let noise_shape = noise_arr.arr.shape().to_vec();
        if noise_arr.stride != noise_arr.width {
            return Err(CoreError::new_err("noise: must be C-contiguous"));
        }
        let ticks = ticks
            .as_slice()
            .map_err(|_| CoreError::new_err("ticks: must be contiguous"))?;
        let calibration = Strided::new(calibration, "calibration", true)?;
        let c = CALIBRATION_DIM * self.inner.n_cameras();
        if calibration.n != n || calibration.width != c || calibration.stride != c {
            return Err(Error::shape(
                "calibration",
                format!(
                    "a C-contiguous ({n}, {}, {CALIBRATION_DIM}) array",
                    self.inner.n_cameras()
                ),
                format!("{:?}", calibration.arr.shape()),
            )
            .into());
        }
        let ids: Vec<usize> = match ids {
            None => (0..n).collect(),
            Some(v) => v
                .as_array()
                .iter()
                .map(|&i| non_negative("ids", i))
                .collect::<PyResult<_>>()?,
        };
        let t = &self.inner;
        let (k, s, m, d) = (
            t.term_names().len(),
            t.stage_names().len(),
            t.measure_names().len(),
            t.state_dim(),
        );
        let mut reward = vec![0.0; n];
        let mut weighted = vec![0.0; n * k];
        let mut stages = vec![false; n * s];
        let mut success = vec![false; n];
        let mut failed = vec![false; n];
        let mut measures = vec![0.0; n * m];
        let mut state = vec![0.0; n * d];
        let mut wrench = vec![0.0; n * 6 * t.n_arms()];
        let noise_values = noise_arr.values();
        let noise = Noise {
            table: if noise_arr.n == n { noise_values } else { &[] },
            ticks_per_table: if noise_shape.len() == 3 {
                noise_shape[1]
            } else {
                0
            },
            ticks,
            calibration: calibration.values(),
        };
        let input = TickInputs {
            sim,
            params: p.rows("params")?,
            ids: &ids,
            update,
            weights: &weights,
            noise,
        };
        t.tick(
            &input,
            &mut eq_rows,
            &mut live_rows,
            TickOutputs {
                reward: &mut reward,
                weighted: &mut weighted,
                stages: &mut stages,
                success: &mut success,
                failed: &mut failed,
                measures: &mut measures,
                state: &mut state,
                wrench: &mut wrench,
            },
        )?;
        drop(live_rw);
        drop(arrays);
        if eq != eq_before {
            write_eq(eq_active, &eq, &eq_before, neq)?;
        }
        let rows = |v: Vec<f64>, cols: usize| -> PyResult<Py<PyAny>> {
            Ok(PyArray1::from_vec(py, v)
                .reshape([n, cols])?
                .into_any()
                .unbind())
        };
        let major = |v: Vec<f64>, rows: usize| -> PyResult<Py<PyAny>> {
            Ok(PyArray1::from_vec(py, v)
                .reshape([rows, n])?
                .into_any()
                .unbind())
        };
        let flags = |v: Vec<bool>| PyArray1::from_vec(py, v).into_any().unbind();
        Ok(TickResult {
            reward: PyArray1::from_vec(py, reward).into_any().unbind(),
            weighted: major(weighted, k)?,
            stages: PyArray1::from_vec(py, stages)
                .reshape([s, n])?
                .into_any()
                .unbind(),
            success: flags(success),
            failed: flags(failed),
            measures: rows(measures, m)?,
            state: rows(state, d)?,
            wrench: rows(wrench, 6 * t.n_arms())?,
        })
    }
}

fn params_is_2d(obj: &Bound<'_, PyAny>) -> bool {
    obj.cast::<PyArrayDyn<f64>>()
        .map(|a| a.ndim() == 2)
        .unwrap_or(false)
}

/// Writes the changed `eq_active` entries back (`obj[i, j] = value`, any dtype).
fn write_eq(obj: &Bound<'_, PyAny>, eq: &[f64], before: &[f64], neq: usize) -> PyResult<()> {
    for (idx, (now, was)) in eq.iter().zip(before).enumerate() {
        if now != was {
            obj.set_item((idx / neq, idx % neq), *now != 0.0)?;
        }
    }
    Ok(())
}

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<TaskHooks>()?;
    m.add_class::<TickResult>()?;
    Ok(())
}
