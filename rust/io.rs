//! Observation streams and their history windows.
//!
//! Two streams are kept per step, each `n` values wide (`n = 7 * n_arms`): the execution `E`
//! (measured pose) and the command `C` (what was sent). A window holds the last `t_obs` steps,
//! oldest first. The flattened `state` follows the paper's order per timestep: for mode `EC`,
//! row `t` is `[E_t, C_t]`, rows oldest to newest.

use crate::error::{check_finite, check_len, Error, Result};
use std::fmt;
use std::str::FromStr;

/// Which proprioceptive streams a policy sees.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObsMode {
    /// Execution history only.
    E,
    /// Command history only.
    C,
    /// Execution and command history, `[E_t, C_t]` per timestep.
    EC,
}

impl ObsMode {
    /// Valid spellings, for messages.
    pub const VALID: &'static str = "\"E\", \"C\" or \"EC\"";

    /// Parses `"E"`, `"C"` or `"EC"` (exact, case-sensitive).
    pub fn parse(s: &str) -> Result<ObsMode> {
        match s {
            "E" => Ok(ObsMode::E),
            "C" => Ok(ObsMode::C),
            "EC" => Ok(ObsMode::EC),
            other => Err(Error::invalid(format!(
                "obs_mode: expected {}, got {other:?}",
                ObsMode::VALID
            ))),
        }
    }

    /// The canonical string.
    pub fn as_str(&self) -> &'static str {
        match self {
            ObsMode::E => "E",
            ObsMode::C => "C",
            ObsMode::EC => "EC",
        }
    }

    /// Number of streams in the state (1 or 2).
    pub fn streams(&self) -> usize {
        match self {
            ObsMode::EC => 2,
            _ => 1,
        }
    }

    /// Whether the execution stream is part of the state.
    pub fn has_execution(&self) -> bool {
        matches!(self, ObsMode::E | ObsMode::EC)
    }

    /// Whether the command stream is part of the state.
    pub fn has_command(&self) -> bool {
        matches!(self, ObsMode::C | ObsMode::EC)
    }
}

impl FromStr for ObsMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<ObsMode> {
        ObsMode::parse(s)
    }
}

impl fmt::Display for ObsMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// History windows of the execution and command streams.
///
/// A window holds `t_obs` rows `stride` pushes apart, oldest first: with stride `s` the rows are
/// the pushes `t - (t_obs - 1) s, ..., t - s, t` (the paper's 9 model steps at 20 Hz are
/// `t_obs = 9`, `s = 3` control ticks). Stored as contiguous row-major `(t_obs, n)` blocks, shifted
/// on every push (the windows are small), so [`ObsHistory::execution`] and
/// [`ObsHistory::command`] are plain slices; with `s > 1` the last `(t_obs - 1) s + 1` pushes are
/// kept and the window gathered from them. Nothing allocates after construction.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsHistory {
    n: usize,
    t_obs: usize,
    stride: usize,
    e: Vec<f64>,
    c: Vec<f64>,
    /// The last `(t_obs - 1) * stride + 1` pushes (empty when `stride == 1`).
    span_e: Vec<f64>,
    span_c: Vec<f64>,
}

impl ObsHistory {
    /// A history of `t_obs >= 1` steps of `n >= 1` values per stream, filled with zeros.
    pub fn new(n: usize, t_obs: usize) -> Result<ObsHistory> {
        if n == 0 {
            return Err(Error::invalid("n: values per stream must be at least 1"));
        }
        if t_obs == 0 {
            return Err(Error::invalid("obs_history: must be at least 1"));
        }
        let len = n
            .checked_mul(t_obs)
            .filter(|&l| l <= 1 << 24)
            .ok_or_else(|| Error::invalid("obs_history: window too large"))?;
        Ok(ObsHistory {
            n,
            t_obs,
            stride: 1,
            e: vec![0.0; len],
            c: vec![0.0; len],
            span_e: Vec::new(),
            span_c: Vec::new(),
        })
    }

    /// As [`ObsHistory::new`], with rows `stride >= 1` pushes apart.
    pub fn with_stride(n: usize, t_obs: usize, stride: usize) -> Result<ObsHistory> {
        let mut h = ObsHistory::new(n, t_obs)?;
        if stride == 0 {
            return Err(Error::invalid("history_stride: must be at least 1"));
        }
        if stride > 1 {
            let span = (t_obs - 1)
                .checked_mul(stride)
                .and_then(|r| (r + 1).checked_mul(n))
                .filter(|&l| l <= 1 << 24)
                .ok_or_else(|| Error::invalid("history_stride: window too large"))?;
            h.stride = stride;
            h.span_e = vec![0.0; span];
            h.span_c = vec![0.0; span];
        }
        Ok(h)
    }

    /// Pushes between rows of the window.
    pub fn stride(&self) -> usize {
        self.stride
    }

    fn shift_in(buf: &mut [f64], n: usize, row: &[f64]) {
        let len = buf.len();
        buf.copy_within(n.., 0);
        buf[len - n..].copy_from_slice(row);
    }

    fn gather(&mut self) {
        let (n, s) = (self.n, self.stride);
        for k in 0..self.t_obs {
            let src = k * s * n;
            self.e[k * n..(k + 1) * n].copy_from_slice(&self.span_e[src..src + n]);
            self.c[k * n..(k + 1) * n].copy_from_slice(&self.span_c[src..src + n]);
        }
    }

    /// Values per stream and step.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Window length in steps.
    pub fn t_obs(&self) -> usize {
        self.t_obs
    }

    fn check(&self, e: &[f64], c: &[f64]) -> Result<()> {
        check_len("execution", e, self.n, "")?;
        check_len("command", c, self.n, "")?;
        check_finite("execution", e)?;
        check_finite("command", c)
    }

    /// Fills the whole window with `e` and `c`.
    pub fn reset(&mut self, e: &[f64], c: &[f64]) -> Result<()> {
        self.check(e, c)?;
        for row in self.e.chunks_exact_mut(self.n) {
            row.copy_from_slice(e);
        }
        for row in self.c.chunks_exact_mut(self.n) {
            row.copy_from_slice(c);
        }
        for row in self.span_e.chunks_exact_mut(self.n) {
            row.copy_from_slice(e);
        }
        for row in self.span_c.chunks_exact_mut(self.n) {
            row.copy_from_slice(c);
        }
        Ok(())
    }

    /// Appends a step, dropping the oldest.
    pub fn push(&mut self, e: &[f64], c: &[f64]) -> Result<()> {
        self.check(e, c)?;
        let n = self.n;
        if self.stride == 1 {
            Self::shift_in(&mut self.e, n, e);
            Self::shift_in(&mut self.c, n, c);
        } else {
            Self::shift_in(&mut self.span_e, n, e);
            Self::shift_in(&mut self.span_c, n, c);
            self.gather();
        }
        Ok(())
    }

    /// Execution window, row-major `(t_obs, n)`, oldest first.
    pub fn execution(&self) -> &[f64] {
        &self.e
    }

    /// Command window, row-major `(t_obs, n)`, oldest first.
    pub fn command(&self) -> &[f64] {
        &self.c
    }

    /// Newest execution row.
    pub fn execution_now(&self) -> &[f64] {
        &self.e[self.e.len() - self.n..]
    }

    /// Newest command row.
    pub fn command_now(&self) -> &[f64] {
        &self.c[self.c.len() - self.n..]
    }

    /// Length of the flattened state for `mode`: `t_obs * n * mode.streams()`.
    pub fn state_dim(&self, mode: ObsMode) -> usize {
        self.t_obs * self.n * mode.streams()
    }

    /// Writes the flattened state for `mode` into `out` (length [`ObsHistory::state_dim`]):
    /// per timestep oldest to newest, `[E_t]`, `[C_t]` or `[E_t, C_t]`.
    pub fn write_state(&self, mode: ObsMode, out: &mut [f64]) -> Result<()> {
        check_len("state", out, self.state_dim(mode), "")?;
        match mode {
            ObsMode::E => out.copy_from_slice(&self.e),
            ObsMode::C => out.copy_from_slice(&self.c),
            ObsMode::EC => {
                let n = self.n;
                for ((row, e), c) in out
                    .chunks_exact_mut(2 * n)
                    .zip(self.e.chunks_exact(n))
                    .zip(self.c.chunks_exact(n))
                {
                    row[..n].copy_from_slice(e);
                    row[n..].copy_from_slice(c);
                }
            }
        }
        Ok(())
    }

    /// The flattened state for `mode` as a new vector (see [`ObsHistory::write_state`]).
    pub fn state(&self, mode: ObsMode) -> Vec<f64> {
        let mut out = vec![0.0; self.state_dim(mode)];
        // The length matches by construction.
        let _ = self.write_state(mode, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_modes() {
        assert_eq!(ObsMode::parse("E").unwrap(), ObsMode::E);
        assert_eq!("C".parse::<ObsMode>().unwrap(), ObsMode::C);
        assert_eq!(ObsMode::parse("EC").unwrap(), ObsMode::EC);
        let e = ObsMode::parse("ec").unwrap_err().to_string();
        assert!(
            e.contains("\"E\", \"C\" or \"EC\"") && e.contains("obs_mode"),
            "{e}"
        );
        assert!(ObsMode::parse("CE").is_err());
        assert_eq!(ObsMode::EC.to_string(), "EC");
    }

    #[test]
    fn history_order_and_state_layout() {
        let mut h = ObsHistory::new(2, 3).unwrap();
        h.reset(&[1.0, 1.5], &[-1.0, -1.5]).unwrap();
        assert_eq!(h.execution(), &[1.0, 1.5, 1.0, 1.5, 1.0, 1.5]);
        h.push(&[2.0, 2.5], &[-2.0, -2.5]).unwrap();
        h.push(&[3.0, 3.5], &[-3.0, -3.5]).unwrap();
        assert_eq!(h.execution(), &[1.0, 1.5, 2.0, 2.5, 3.0, 3.5]);
        h.push(&[4.0, 4.5], &[-4.0, -4.5]).unwrap();
        assert_eq!(h.execution(), &[2.0, 2.5, 3.0, 3.5, 4.0, 4.5]);
        assert_eq!(h.command(), &[-2.0, -2.5, -3.0, -3.5, -4.0, -4.5]);
        assert_eq!(h.execution_now(), &[4.0, 4.5]);
        assert_eq!(h.command_now(), &[-4.0, -4.5]);
        assert_eq!(h.state(ObsMode::E), h.execution());
        assert_eq!(h.state(ObsMode::C), h.command());
        assert_eq!(
            h.state(ObsMode::EC),
            vec![2.0, 2.5, -2.0, -2.5, 3.0, 3.5, -3.0, -3.5, 4.0, 4.5, -4.0, -4.5]
        );
        assert_eq!(h.state_dim(ObsMode::EC), 12);
        assert_eq!(h.state_dim(ObsMode::E), 6);
    }

    #[test]
    fn single_step_window() {
        let mut h = ObsHistory::new(1, 1).unwrap();
        h.reset(&[1.0], &[2.0]).unwrap();
        h.push(&[3.0], &[4.0]).unwrap();
        assert_eq!(h.state(ObsMode::EC), vec![3.0, 4.0]);
    }

    #[test]
    fn history_validates() {
        assert!(ObsHistory::new(0, 3).is_err());
        assert!(ObsHistory::new(7, 0).is_err());
        assert!(ObsHistory::new(usize::MAX, 3).is_err());
        let mut h = ObsHistory::new(2, 2).unwrap();
        assert!(matches!(
            h.push(&[1.0], &[1.0, 2.0]),
            Err(Error::Shape { .. })
        ));
        assert!(matches!(
            h.push(&[1.0, f64::NAN], &[1.0, 2.0]),
            Err(Error::NonFinite { .. })
        ));
        assert!(h.reset(&[1.0, 2.0], &[1.0]).is_err());
        let mut out = [0.0; 3];
        assert!(h.write_state(ObsMode::E, &mut out).is_err());
    }

    #[test]
    fn strided_windows_take_every_stride_th_push() {
        let mut h = ObsHistory::with_stride(1, 3, 2).unwrap();
        assert!(ObsHistory::with_stride(1, 3, 0).is_err());
        h.reset(&[0.0], &[0.0]).unwrap();
        for v in 1..=6 {
            h.push(&[v as f64], &[-(v as f64)]).unwrap();
        }
        assert_eq!(h.execution(), &[2.0, 4.0, 6.0]);
        assert_eq!(h.command(), &[-2.0, -4.0, -6.0]);
        h.push(&[7.0], &[-7.0]).unwrap();
        assert_eq!(h.execution(), &[3.0, 5.0, 7.0]);
        assert_eq!(h.execution_now(), &[7.0]);
    }
}
