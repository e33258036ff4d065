//! Action-chunk execution under inference latency: one policy-agnostic state machine.
//!
//! An action-chunking policy predicts `H` *model steps* (a chunk, `H x D` commands) from one
//! observation; the robot runs at a faster *control rate*, `k` control ticks per model step (the
//! paper: `H = 30`, execution horizon `E = 15`, `k = 3` at 60 Hz). Inference takes `d` control
//! ticks (latency; see [`crate::latency`] for seconds-to-ticks). [`ChunkExecutor`] holds the
//! command buffer and yields one `D`-dimensional command per control tick.
//!
//! # Time line and protocol
//!
//! Ticks are counted from 0 after [`ChunkExecutor::reset`]; `now` is the tick whose command the
//! next [`ChunkExecutor::tick`] returns. Per control tick the caller does:
//!
//! 1. if [`ChunkExecutor::needs_inference`]: take the observation of this tick, call
//!    [`ChunkExecutor::begin_inference`] with the latency `d` of this inference (it returns the
//!    committed prefix and mask), run the policy and hand its chunk to
//!    [`ChunkExecutor::deliver_chunk`] — at once (simulated latency) or on any later tick before
//!    the chunk is due (`t0 + d`, `t0` the tick of `begin_inference`);
//! 2. [`ChunkExecutor::tick`] returns the command to send at this tick.
//!
//! The state machine is strict: `tick` while an inference is due, `begin_inference` when none
//! is due, `deliver_chunk` with nothing awaiting a chunk, or a chunk still missing at its tick
//! are [`Error::InvalidState`]. Before the first chunk takes effect (and whenever no chunk
//! covers a tick) the robot holds its last command (after `reset`: the initial command).
//!
//! # Interpolation (the same in every mode)
//!
//! A chunk `c_0 .. c_{H-1}` is laid on its own time line of `H * k` ticks, tick `tau = j*k + r`
//! (`0 <= r < k`) of model step `j`. Model step `j` is reached at the *end* of its `k` ticks
//! (the policy predicts the future `X_{t+1 .. t+H}`), and the ticks before are linear in between:
//!
//! ```text
//! value(tau) = (1 - w) * c_{j-1} + w * c_j,   w = (r + 1) / k,   c_{-1} = anchor
//! ```
//!
//! The *anchor* is the command being executed when the inference starts (the last command sent
//! before `t0`; the initial command at tick 0). So `value(k - 1) = c_0`, and with `k = 1` the
//! chunk is used step by step. Every component is interpolated as a plain number: angles are not
//! unwrapped, so chunks must keep angles continuous (no jump across ±pi inside a chunk).
//!
//! # Modes
//!
//! * [`ChunkMode::Sync`]: at `t0` the robot holds its last command for `d` ticks; the chunk's
//!   time line starts at `t0 + d` (its tick 0 runs at `t0 + d`, interpolated from the held
//!   command). After `E * k` ticks of it the next inference starts (period `E * k + d`).
//!   Any latency is accepted (the robot just holds longer).
//! * [`ChunkMode::NaiveAsync`]: inferences start every `E * k` ticks; during an inference the
//!   robot keeps executing the old buffer. The new chunk's time line starts at `t0` (it was
//!   planned from the observation at `t0`) and it replaces the buffer from tick `t0 + d`: its
//!   first `d` ticks are discarded (the paper's "discard the first k steps"), so a jump appears
//!   wherever the new plan disagrees with the old one.
//! * [`ChunkMode::Inpaint`]: the same schedule, and `begin_inference` returns the *committed
//!   prefix* on the new chunk's model-step grid (the paper's appendix B, length `H`, model
//!   steps): `n_c = ceil(d / k)` committed model steps; row `j < n_c` is the command the old
//!   buffer puts at the end of model step `j` of the new chunk, tick `t0 + (j + 1) * k - 1`;
//!   rows `n_c ..` repeat row `n_c - 1` (or the current command if `n_c = 0`); the mask is 1 on
//!   the first `n_c` rows, 0 elsewhere. On delivery the generated prefix (rows `< n_c`) is
//!   discarded and replaced by the committed rows. As every chunk starts on the same model-step
//!   grid (`E * k` ticks apart), the executed commands follow the old buffer exactly up to tick
//!   `t0 + n_c * k - 1` (the switch is effectively rounded up to a model-step boundary), and the
//!   first generated model step `n_c` is interpolated from the last committed one.
//! * [`ChunkMode::TemporalEnsemble`] (ACT): a new inference every model step (`k` ticks), so
//!   `exec_horizon` must be 1 (LeRobot requires `n_action_steps == 1` for it). A chunk planned at
//!   `t0` covers ticks `t0 .. t0 + H*k - 1` and becomes usable at `t0 + d`; inferences overlap
//!   when `d > k` (a pipelined policy server). Each tick's command is the weighted mean of the
//!   values of all usable chunks covering it, weight `exp(-m * i)`, `i = 0` for the oldest
//!   chunk (weighted most, as in ACT), `m = ensemble_m` (default 0.01).
//!
//! For `Sync` and `TemporalEnsemble` nothing of the new chunk's time line is committed: the
//! prefix repeats the current command and the mask is all zeros. `NaiveAsync` returns the same
//! prefix and mask as `Inpaint` (it only does not use them).
//!
//! Chunk values must be finite and at most [`MAX_CHUNK_MAGNITUDE`] in magnitude (rejected with
//! an error naming the entry, state unchanged), so no command the executor emits is non-finite.
//!
//! # Latency limits (rejected with [`Error::InvalidArgument`], state unchanged)
//!
//! * `NaiveAsync`, `Inpaint`: `d <= min(E, H - E) * k`. The old buffer only covers `(H - E) * k`
//!   ticks after `t0` (what is left of it), and with `d > E * k` the next inference would start
//!   before this one returned (one inference at a time). Paper values: 45 ticks = 0.75 s.
//! * `TemporalEnsemble`: `d <= (H - 1) * k`, which keeps every tick from `d` on covered by a
//!   usable chunk for any sequence of latencies up to the limit.
//! * `Sync`: none.
//!
//! The hot path (`needs_inference`, `begin_inference`, `deliver_chunk`, `tick`) does not
//! allocate: every buffer is sized in [`ChunkExecutor::new`].

use crate::error::{check_finite, check_len, Error, Result};

/// Largest magnitude of a chunk value. Interpolation and the temporal-ensemble mean (of at most
/// [`MAX_HORIZON`] chunks, weights <= 1) then stay finite; a larger value is rejected, so the
/// executor never emits a non-finite command from finite input.
pub const MAX_CHUNK_MAGNITUDE: f64 = 1e300;

/// Largest accepted `horizon` (model steps per chunk).
pub const MAX_HORIZON: usize = 512;
/// Largest accepted command dimension.
pub const MAX_DIM: usize = 128;
/// Largest accepted `interp` (control ticks per model step).
pub const MAX_INTERP: usize = 1000;

/// How a new chunk joins the one being executed (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkMode {
    /// Hold the last command during inference, then execute the new chunk from its start.
    Sync,
    /// Keep executing the old buffer; switch to the new chunk when it arrives.
    NaiveAsync,
    /// ACT's temporal ensembling over all chunks covering a tick.
    TemporalEnsemble,
    /// Naive async plus the committed prefix handed to the policy (paper, appendix B).
    Inpaint,
}

impl ChunkMode {
    /// All modes, in documentation order.
    pub const ALL: [ChunkMode; 4] = [
        ChunkMode::Sync,
        ChunkMode::NaiveAsync,
        ChunkMode::TemporalEnsemble,
        ChunkMode::Inpaint,
    ];

    /// The mode's name: `"sync"`, `"naive_async"`, `"temporal_ensemble"` or `"inpaint"`.
    pub fn as_str(self) -> &'static str {
        match self {
            ChunkMode::Sync => "sync",
            ChunkMode::NaiveAsync => "naive_async",
            ChunkMode::TemporalEnsemble => "temporal_ensemble",
            ChunkMode::Inpaint => "inpaint",
        }
    }

    /// Parses a mode name (exactly as [`ChunkMode::as_str`] writes it).
    pub fn parse(s: &str) -> Result<Self> {
        ChunkMode::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| {
                Error::invalid(format!(
                    "mode: expected one of \"sync\", \"naive_async\", \"temporal_ensemble\", \
                     \"inpaint\", got {s:?}"
                ))
            })
    }

    fn is_async(self) -> bool {
        matches!(self, ChunkMode::NaiveAsync | ChunkMode::Inpaint)
    }
}

/// Parameters of a [`ChunkExecutor`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChunkConfig {
    /// `H`: model steps per chunk (1 ..= [`MAX_HORIZON`]).
    pub horizon: usize,
    /// `E`: model steps executed per chunk before the next inference starts (1 ..= `H`; 1 for
    /// temporal ensembling).
    pub exec_horizon: usize,
    /// `k`: control ticks per model step (1 ..= [`MAX_INTERP`]).
    pub interp: usize,
    /// How chunks are joined.
    pub mode: ChunkMode,
    /// Temporal-ensembling coefficient `m >= 0` (finite); unused by the other modes.
    pub ensemble_m: f64,
}

impl Default for ChunkConfig {
    /// The paper's timing (`H = 30`, `E = 15`, `k = 3`) with inpainting and `m = 0.01`.
    fn default() -> Self {
        ChunkConfig {
            horizon: 30,
            exec_horizon: 15,
            interp: 3,
            mode: ChunkMode::Inpaint,
            ensemble_m: 0.01,
        }
    }
}

impl ChunkConfig {
    /// Checks every parameter; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        let (h, e, k) = (self.horizon, self.exec_horizon, self.interp);
        if !(1..=MAX_HORIZON).contains(&h) {
            return Err(Error::invalid(format!(
                "horizon: must be in 1..={MAX_HORIZON} model steps, got {h}"
            )));
        }
        if !(1..=MAX_INTERP).contains(&k) {
            return Err(Error::invalid(format!(
                "interp: must be in 1..={MAX_INTERP} control ticks per model step, got {k}"
            )));
        }
        if !(1..=h).contains(&e) {
            return Err(Error::invalid(format!(
                "exec_horizon: must be in 1..=horizon ({h}) model steps, got {e}"
            )));
        }
        if self.mode == ChunkMode::TemporalEnsemble && e != 1 {
            return Err(Error::invalid(format!(
                "exec_horizon: temporal_ensemble starts a new inference every model step, so \
                 exec_horizon must be 1 (as LeRobot's n_action_steps == 1), got {e}"
            )));
        }
        if !self.ensemble_m.is_finite() || self.ensemble_m < 0.0 {
            return Err(Error::invalid(format!(
                "ensemble_m: must be finite and >= 0, got {}",
                self.ensemble_m
            )));
        }
        Ok(())
    }

    /// Largest accepted latency in control ticks (`None`: unbounded, `Sync`).
    pub fn max_latency_ticks(&self) -> Option<u64> {
        let (h, e, k) = (
            self.horizon as u64,
            self.exec_horizon as u64,
            self.interp as u64,
        );
        match self.mode {
            ChunkMode::Sync => None,
            ChunkMode::NaiveAsync | ChunkMode::Inpaint => Some(e.min(h - e) * k),
            ChunkMode::TemporalEnsemble => Some((h - 1) * k),
        }
    }
}

/// One chunk and where it sits on the executor's time line.
#[derive(Debug, Clone)]
struct Chunk {
    /// Tick of `begin_inference`.
    begun: u64,
    /// Absolute tick of the chunk's own tick 0.
    start: u64,
    /// First tick at which the chunk is used (`begun + latency`).
    effect: u64,
    /// Latency of its inference (ticks).
    latency: u64,
    delivered: bool,
    /// `c_{-1}`: the command being executed at `begun` (D values).
    anchor: Vec<f64>,
    /// `H x D` model steps, row-major.
    steps: Vec<f64>,
}

impl Chunk {
    fn new(horizon: usize, dim: usize) -> Self {
        Chunk {
            begun: 0,
            start: 0,
            effect: 0,
            latency: 0,
            delivered: false,
            anchor: vec![0.0; dim],
            steps: vec![0.0; horizon * dim],
        }
    }

    /// The interpolated command at absolute tick `t`, or `None` outside the chunk's ticks.
    fn value_into(&self, t: u64, k: usize, out: &mut [f64]) -> Option<()> {
        let dim = out.len();
        let tau = usize::try_from(t.checked_sub(self.start)?).ok()?;
        let (j, r) = (tau / k, tau % k);
        if j * dim >= self.steps.len() {
            return None;
        }
        let b = &self.steps[j * dim..(j + 1) * dim];
        let a = if j == 0 {
            &self.anchor[..]
        } else {
            &self.steps[(j - 1) * dim..j * dim]
        };
        let w = (r + 1) as f64 / k as f64;
        for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
            *o = (1.0 - w) * x + w * y;
        }
        Some(())
    }
}

/// The chunk executor (see the module documentation for the semantics).
#[derive(Debug, Clone)]
pub struct ChunkExecutor {
    cfg: ChunkConfig,
    dim: usize,
    ready: bool,
    /// The tick whose command the next `tick()` returns.
    now: u64,
    /// Tick at which the next inference starts (`u64::MAX`: none scheduled).
    next_inference: u64,
    /// The last command sent (the initial command after reset).
    last: Vec<f64>,
    // Sync / NaiveAsync / Inpaint: the executing chunk and at most one inference in flight.
    active: Chunk,
    has_active: bool,
    pending: Chunk,
    has_pending: bool,
    // TemporalEnsemble: ring of chunks; sequence numbers `first_live .. next_seq` are live,
    // `next_deliver` is the oldest one still awaiting its chunk.
    ring: Vec<Chunk>,
    first_live: u64,
    next_seq: u64,
    next_deliver: u64,
    // Outputs and scratch.
    prefix: Vec<f64>,
    mask: Vec<f64>,
    n_committed: usize,
    out: Vec<f64>,
    acc: Vec<f64>,
    n_inferences: u64,
}

impl ChunkExecutor {
    /// A new executor for `dim`-dimensional commands (1 ..= [`MAX_DIM`]). Call
    /// [`ChunkExecutor::reset`] before anything else.
    pub fn new(dim: usize, cfg: ChunkConfig) -> Result<Self> {
        cfg.validate()?;
        if !(1..=MAX_DIM).contains(&dim) {
            return Err(Error::invalid(format!(
                "dim: must be in 1..={MAX_DIM}, got {dim}"
            )));
        }
        let h = cfg.horizon;
        let ring = if cfg.mode == ChunkMode::TemporalEnsemble {
            // Live chunks started in (now - H*k, now]: at most H of them, one per model step.
            vec![Chunk::new(h, dim); h + 1]
        } else {
            Vec::new()
        };
        Ok(ChunkExecutor {
            dim,
            ready: false,
            now: 0,
            next_inference: u64::MAX,
            last: vec![0.0; dim],
            active: Chunk::new(h, dim),
            has_active: false,
            pending: Chunk::new(h, dim),
            has_pending: false,
            ring,
            first_live: 0,
            next_seq: 0,
            next_deliver: 0,
            prefix: vec![0.0; h * dim],
            mask: vec![0.0; h],
            n_committed: 0,
            out: vec![0.0; dim],
            acc: vec![0.0; dim],
            n_inferences: 0,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ChunkConfig {
        &self.cfg
    }

    /// Command dimension `D`.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The tick whose command the next [`ChunkExecutor::tick`] returns (= ticks emitted).
    pub fn now(&self) -> u64 {
        self.now
    }

    /// Inferences begun since the last reset.
    pub fn n_inferences(&self) -> u64 {
        self.n_inferences
    }

    /// The last command sent (the initial command right after reset).
    pub fn last_command(&self) -> &[f64] {
        &self.last
    }

    /// Largest accepted latency in ticks (`None` for `Sync`: unbounded).
    pub fn max_latency_ticks(&self) -> Option<u64> {
        self.cfg.max_latency_ticks()
    }

    /// Whether some inference has begun and its chunk has not been delivered yet.
    pub fn awaiting_chunk(&self) -> bool {
        if self.cfg.mode == ChunkMode::TemporalEnsemble {
            self.next_deliver < self.next_seq
        } else {
            self.has_pending && !self.pending.delivered
        }
    }

    /// Starts an episode: the robot holds `initial` (`D` values, finite) until the first
    /// chunk takes effect; the first inference is due at tick 0. Forgets every chunk.
    pub fn reset(&mut self, initial: &[f64]) -> Result<()> {
        check_len("initial_command", initial, self.dim, "")?;
        check_finite("initial_command", initial)?;
        self.last.copy_from_slice(initial);
        self.ready = true;
        self.now = 0;
        self.next_inference = 0;
        self.has_active = false;
        self.has_pending = false;
        self.first_live = 0;
        self.next_seq = 0;
        self.next_deliver = 0;
        self.n_committed = 0;
        self.n_inferences = 0;
        Ok(())
    }

    fn require_ready(&self, what: &str) -> Result<()> {
        if self.ready {
            Ok(())
        } else {
            Err(Error::InvalidState(format!(
                "{what}: call reset(initial_command) first"
            )))
        }
    }

    /// True at the ticks where a new inference starts (then call
    /// [`ChunkExecutor::begin_inference`] before [`ChunkExecutor::tick`]).
    pub fn needs_inference(&self) -> bool {
        self.ready && self.now == self.next_inference
    }

    fn missing_chunk(c: &Chunk) -> Error {
        Error::InvalidState(format!(
            "the chunk of the inference begun at tick {} (latency {} ticks) was not delivered \
             by tick {}: call deliver_chunk before then",
            c.begun, c.latency, c.effect
        ))
    }

    /// Brings the buffers up to tick `now`: activates a due chunk, retires finished ones.
    fn advance(&mut self) -> Result<()> {
        let now = self.now;
        if self.cfg.mode == ChunkMode::TemporalEnsemble {
            let span = (self.cfg.horizon * self.cfg.interp) as u64;
            let cap = self.ring.len() as u64;
            if self.next_deliver < self.next_seq {
                let c = &self.ring[(self.next_deliver % cap) as usize];
                if c.effect <= now {
                    return Err(Self::missing_chunk(c));
                }
            }
            while self.first_live < self.next_deliver {
                let c = &self.ring[(self.first_live % cap) as usize];
                if c.start.saturating_add(span) <= now {
                    self.first_live += 1;
                } else {
                    break;
                }
            }
        } else if self.has_pending && self.pending.effect <= now {
            if !self.pending.delivered {
                return Err(Self::missing_chunk(&self.pending));
            }
            std::mem::swap(&mut self.active, &mut self.pending);
            self.has_active = true;
            self.has_pending = false;
            if self.cfg.mode == ChunkMode::Sync {
                let run = (self.cfg.exec_horizon * self.cfg.interp) as u64;
                self.next_inference = self.active.effect.saturating_add(run);
            }
        }
        Ok(())
    }

    /// Starts the inference due at this tick, with a latency of `latency_ticks` control ticks.
    ///
    /// Returns the committed prefix (`H x D`, row-major) and its validity mask (`H` values, 1.0
    /// for committed model steps, 0.0 for padding); see the module documentation for what they
    /// hold in each mode. Both stay valid until the next call that changes the executor.
    ///
    /// Errors: no inference due at this tick, a latency above
    /// [`ChunkExecutor::max_latency_ticks`] (nothing changes), or an earlier chunk missing.
    pub fn begin_inference(&mut self, latency_ticks: u64) -> Result<(&[f64], &[f64])> {
        self.require_ready("begin_inference")?;
        if !self.needs_inference() {
            let next = if self.next_inference == u64::MAX {
                "none is scheduled while an inference is in flight".to_string()
            } else {
                format!("the next is due at tick {}", self.next_inference)
            };
            return Err(Error::InvalidState(format!(
                "begin_inference: no inference is due at tick {} ({next}); check \
                 needs_inference() first",
                self.now
            )));
        }
        let d = latency_ticks;
        if let Some(limit) = self.max_latency_ticks() {
            if d > limit {
                let why = if self.cfg.mode.is_async() {
                    format!(
                        "min(exec_horizon, horizon - exec_horizon) * interp = min({}, {}) * {}: \
                         the old buffer covers only what is left of it and one inference runs \
                         at a time",
                        self.cfg.exec_horizon,
                        self.cfg.horizon - self.cfg.exec_horizon,
                        self.cfg.interp
                    )
                } else {
                    format!(
                        "(horizon - 1) * interp = {} * {}: later ticks would not be covered by \
                         any chunk",
                        self.cfg.horizon - 1,
                        self.cfg.interp
                    )
                };
                return Err(Error::invalid(format!(
                    "latency_ticks: {d} ticks exceeds the {} limit of {limit} ticks ({why})",
                    self.cfg.mode.as_str()
                )));
            }
        }
        let effect = self.now.checked_add(d).ok_or_else(|| {
            Error::invalid(format!(
                "latency_ticks: {d} ticks overflows the tick counter"
            ))
        })?;
        self.advance()?;
        if self.cfg.mode != ChunkMode::TemporalEnsemble && self.has_pending {
            // Unreachable with the latency limits above; kept as a guard.
            return Err(Error::InvalidState(
                "begin_inference: the previous inference has not taken effect yet".into(),
            ));
        }
        self.write_prefix(d);

        let (now, h, k, e) = (
            self.now,
            self.cfg.horizon,
            self.cfg.interp as u64,
            self.cfg.exec_horizon as u64,
        );
        let slot = match self.cfg.mode {
            ChunkMode::TemporalEnsemble => {
                let cap = self.ring.len() as u64;
                if self.next_seq - self.first_live >= cap {
                    return Err(Error::InvalidState(
                        "begin_inference: internal: temporal-ensemble ring is full".into(),
                    ));
                }
                let idx = (self.next_seq % cap) as usize;
                self.next_seq += 1;
                &mut self.ring[idx]
            }
            _ => {
                self.has_pending = true;
                &mut self.pending
            }
        };
        slot.begun = now;
        slot.start = if self.cfg.mode == ChunkMode::Sync {
            effect
        } else {
            now
        };
        slot.effect = effect;
        slot.latency = d;
        slot.delivered = false;
        slot.anchor.copy_from_slice(&self.last);
        debug_assert_eq!(slot.steps.len(), h * self.dim);
        self.next_inference = match self.cfg.mode {
            ChunkMode::Sync => u64::MAX,
            ChunkMode::NaiveAsync | ChunkMode::Inpaint => now.saturating_add(e * k),
            ChunkMode::TemporalEnsemble => now.saturating_add(k),
        };
        self.n_inferences += 1;
        Ok((&self.prefix, &self.mask))
    }

    /// Fills `prefix` / `mask` for an inference begun now with latency `d`.
    fn write_prefix(&mut self, d: u64) {
        let (h, k, dim) = (self.cfg.horizon, self.cfg.interp, self.dim);
        let n_c = if self.cfg.mode.is_async() {
            // d <= (H - E) * k, so n_c <= H.
            (d.div_ceil(k as u64) as usize).min(h)
        } else {
            0
        };
        for j in 0..n_c {
            let t = self.now + ((j + 1) * k - 1) as u64;
            let row = &mut self.prefix[j * dim..(j + 1) * dim];
            let covered = self.has_active && self.active.value_into(t, k, row).is_some();
            if !covered {
                row.copy_from_slice(&self.last);
            }
        }
        let (head, tail) = self.prefix.split_at_mut(n_c * dim);
        let pad: &[f64] = if n_c == 0 {
            &self.last
        } else {
            &head[(n_c - 1) * dim..]
        };
        for row in tail.chunks_exact_mut(dim) {
            row.copy_from_slice(pad);
        }
        for (j, m) in self.mask.iter_mut().enumerate() {
            *m = if j < n_c { 1.0 } else { 0.0 };
        }
        self.n_committed = n_c;
    }

    /// Delivers the chunk (`H x D` values, row-major, finite) of the oldest inference that is
    /// awaiting one. It takes effect at `t0 + latency` whatever the tick of delivery. In
    /// `Inpaint` mode its first `ceil(d / k)` rows (the generated prefix) are replaced by the
    /// committed prefix. On error nothing changes.
    pub fn deliver_chunk(&mut self, chunk: &[f64]) -> Result<()> {
        self.require_ready("deliver_chunk")?;
        if !self.awaiting_chunk() {
            return Err(Error::InvalidState(
                "deliver_chunk: no inference is awaiting a chunk (call begin_inference first)"
                    .into(),
            ));
        }
        let (h, dim) = (self.cfg.horizon, self.dim);
        check_len(
            "chunk",
            chunk,
            h * dim,
            &format!("{} values (horizon {h} x dim {dim})", h * dim),
        )?;
        if let Some(i) = chunk.iter().position(|v| !v.is_finite()) {
            return Err(Error::non_finite(format!(
                "chunk[{}, {}]",
                i / dim,
                i % dim
            )));
        }
        if let Some(i) = chunk.iter().position(|v| v.abs() > MAX_CHUNK_MAGNITUDE) {
            return Err(Error::invalid(format!(
                "chunk[{}, {}] = {:e}: magnitude above {MAX_CHUNK_MAGNITUDE:e}, which the \
                 executor cannot interpolate or average without overflowing",
                i / dim,
                i % dim,
                chunk[i]
            )));
        }
        let slot = if self.cfg.mode == ChunkMode::TemporalEnsemble {
            let cap = self.ring.len() as u64;
            let idx = (self.next_deliver % cap) as usize;
            self.next_deliver += 1;
            &mut self.ring[idx]
        } else {
            &mut self.pending
        };
        slot.steps.copy_from_slice(chunk);
        if self.cfg.mode == ChunkMode::Inpaint {
            let n = self.n_committed * dim;
            slot.steps[..n].copy_from_slice(&self.prefix[..n]);
        }
        slot.delivered = true;
        Ok(())
    }

    /// The command (`D` values) to send at this control tick; advances the clock by one tick.
    ///
    /// Errors: an inference is due (call [`ChunkExecutor::begin_inference`] first) or a chunk
    /// is due but was not delivered. On error the clock does not move.
    pub fn tick(&mut self) -> Result<&[f64]> {
        self.require_ready("tick")?;
        if self.needs_inference() {
            return Err(Error::InvalidState(format!(
                "tick: an inference is due at tick {}: call begin_inference (and deliver_chunk) \
                 first",
                self.now
            )));
        }
        self.advance()?;
        let (now, k) = (self.now, self.cfg.interp);
        let covered = match self.cfg.mode {
            ChunkMode::Sync => {
                !self.has_pending
                    && self.has_active
                    && self.active.value_into(now, k, &mut self.out).is_some()
            }
            ChunkMode::NaiveAsync | ChunkMode::Inpaint => {
                self.has_active && self.active.value_into(now, k, &mut self.out).is_some()
            }
            ChunkMode::TemporalEnsemble => self.ensemble(),
        };
        if covered {
            self.last.copy_from_slice(&self.out);
        }
        self.now += 1;
        Ok(&self.last)
    }

    /// Temporal ensembling at tick `now` into `out`; false when no usable chunk covers it.
    fn ensemble(&mut self) -> bool {
        let (now, k) = (self.now, self.cfg.interp);
        let cap = self.ring.len() as u64;
        let decay = (-self.cfg.ensemble_m).exp();
        let mut w = 1.0;
        let mut wsum = 0.0;
        let mut n = 0usize;
        self.acc.iter_mut().for_each(|a| *a = 0.0);
        for seq in self.first_live..self.next_seq {
            let c = &self.ring[(seq % cap) as usize];
            if !c.delivered || c.effect > now {
                continue;
            }
            if c.value_into(now, k, &mut self.out).is_none() {
                continue;
            }
            for (a, &v) in self.acc.iter_mut().zip(&self.out) {
                *a += w * v;
            }
            wsum += w;
            w *= decay;
            n += 1;
        }
        if n == 0 {
            return false;
        }
        for (o, &a) in self.out.iter_mut().zip(&self.acc) {
            *o = a / wsum;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(mode: ChunkMode, h: usize, e: usize, k: usize) -> ChunkConfig {
        ChunkConfig {
            horizon: h,
            exec_horizon: e,
            interp: k,
            mode,
            ensemble_m: 0.01,
        }
    }

    fn exec(mode: ChunkMode, h: usize, e: usize, k: usize) -> ChunkExecutor {
        let mut x = ChunkExecutor::new(1, cfg(mode, h, e, k)).unwrap();
        x.reset(&[0.0]).unwrap();
        x
    }

    /// Runs `n` ticks; at each due inference pops the next (latency, chunk) and delivers at once.
    /// Returns the commands and the ticks at which inferences began.
    fn run(x: &mut ChunkExecutor, plan: &[(u64, Vec<f64>)], n: usize) -> (Vec<f64>, Vec<u64>) {
        let mut plan = plan.iter();
        let mut cmds = Vec::new();
        let mut starts = Vec::new();
        for _ in 0..n {
            if x.needs_inference() {
                let (d, c) = plan.next().expect("plan exhausted");
                starts.push(x.now());
                x.begin_inference(*d).unwrap();
                x.deliver_chunk(c).unwrap();
            }
            cmds.push(x.tick().unwrap()[0]);
        }
        (cmds, starts)
    }

    fn assert_close(a: &[f64], b: &[f64]) {
        assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() < 1e-12, "index {i}: {x} vs {y}\n{a:?}\n{b:?}");
        }
    }

    #[test]
    fn sync_holds_during_inference_then_runs_the_chunk_from_its_start() {
        // H = 4, E = 2, k = 2. Inference 1 at tick 0, d = 3: hold 0 on ticks 0..2, the chunk
        // runs from tick 3 (interpolated from the held 0), E*k = 4 ticks. Inference 2 at tick 7,
        // d = 1: hold 20 on tick 7, chunk from tick 8 interpolated from 20.
        let mut x = exec(ChunkMode::Sync, 4, 2, 2);
        let plan = [
            (3, vec![10.0, 20.0, 30.0, 40.0]),
            (1, vec![100.0, 200.0, 300.0, 400.0]),
            (0, vec![1.0, 1.0, 1.0, 1.0]),
        ];
        let (cmds, starts) = run(&mut x, &plan, 14);
        assert_eq!(starts, vec![0, 7, 12]);
        assert_close(
            &cmds,
            &[
                0.0, 0.0, 0.0, 5.0, 10.0, 15.0, 20.0, // inference 1
                20.0, 60.0, 100.0, 150.0, 200.0, // inference 2 (hold 1 tick)
                100.5, 1.0, // inference 3, d = 0: from 200 toward 1
            ],
        );
        assert_eq!(x.n_inferences(), 3);
        assert_eq!(x.max_latency_ticks(), None);
    }

    #[test]
    fn sync_accepts_any_latency_and_prefix_is_empty() {
        let mut x = exec(ChunkMode::Sync, 3, 1, 1);
        let (p, m) = x.begin_inference(1_000).unwrap();
        assert_eq!(p, &[0.0, 0.0, 0.0]);
        assert_eq!(m, &[0.0, 0.0, 0.0]);
        x.deliver_chunk(&[1.0, 2.0, 3.0]).unwrap();
        for _ in 0..1_000 {
            assert_eq!(x.tick().unwrap(), &[0.0]);
        }
        assert_eq!(x.tick().unwrap(), &[1.0]);
        assert!(x.needs_inference());
    }

    #[test]
    fn naive_async_keeps_the_old_buffer_and_switches_when_the_chunk_arrives() {
        // H = 4, E = 2, k = 2: inferences at ticks 0, 4, 8, ... Inference 1 (d = 1): tick 0
        // holds 0, then chunk A from its tick 1. Inference 2 at tick 4 (d = 3): A continues on
        // ticks 4..6 (25, 30, 35), B takes over at tick 7 = its own tick 3 (200): a jump.
        let mut x = exec(ChunkMode::NaiveAsync, 4, 2, 2);
        assert_eq!(x.max_latency_ticks(), Some(4));
        let plan = [
            (1, vec![10.0, 20.0, 30.0, 40.0]),
            (3, vec![100.0, 200.0, 300.0, 400.0]),
            (0, vec![0.0, 0.0, 0.0, 0.0]),
        ];
        let (cmds, starts) = run(&mut x, &plan, 9);
        assert_eq!(starts, vec![0, 4, 8]);
        assert_close(
            &cmds,
            &[0.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 200.0, 100.0],
        );
    }

    #[test]
    fn naive_async_returns_the_committed_prefix_but_does_not_use_it() {
        let mut x = exec(ChunkMode::NaiveAsync, 4, 2, 2);
        let (p, m) = x.begin_inference(1).unwrap();
        assert_eq!(
            (p.to_vec(), m.to_vec()),
            (vec![0.0; 4], vec![1.0, 0.0, 0.0, 0.0])
        );
        x.deliver_chunk(&[10.0, 20.0, 30.0, 40.0]).unwrap();
        for _ in 0..4 {
            x.tick().unwrap();
        }
        let (p, m) = x.begin_inference(3).unwrap();
        assert_eq!(p, &[30.0, 40.0, 40.0, 40.0]);
        assert_eq!(m, &[1.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn inpaint_prefix_mask_and_seamless_join() {
        // Same schedule as the naive-async test. Inference 1 (d = 1) commits one model step,
        // the held 0, so A's row 0 becomes 0. At tick 4 with d = 3: n_c = ceil(3/2) = 2
        // committed model steps, A's values at ticks 5 and 7 (30, 40), padded with 40. B's
        // generated rows 0..1 are replaced, so tick 7 runs 40 (A would have), not 200.
        let mut x = exec(ChunkMode::Inpaint, 4, 2, 2);
        let (p, m) = x.begin_inference(1).unwrap();
        assert_eq!(p, &[0.0; 4]);
        assert_eq!(m, &[1.0, 0.0, 0.0, 0.0]);
        x.deliver_chunk(&[10.0, 20.0, 30.0, 40.0]).unwrap();
        let mut cmds = Vec::new();
        for _ in 0..4 {
            cmds.push(x.tick().unwrap()[0]);
        }
        let (p, m) = x.begin_inference(3).unwrap();
        assert_eq!(p, &[30.0, 40.0, 40.0, 40.0]);
        assert_eq!(m, &[1.0, 1.0, 0.0, 0.0]);
        x.deliver_chunk(&[100.0, 200.0, 300.0, 400.0]).unwrap();
        for _ in 0..4 {
            cmds.push(x.tick().unwrap()[0]);
        }
        // Inference 3 at tick 8, d = 2: n_c = 1, B' (= 30, 40, 300, 400) at tick 9 = 300.
        let (p, m) = x.begin_inference(2).unwrap();
        assert_eq!(p, &[300.0; 4]);
        assert_eq!(m, &[1.0, 0.0, 0.0, 0.0]);
        x.deliver_chunk(&[50.0, 60.0, 70.0, 80.0]).unwrap();
        for _ in 0..4 {
            cmds.push(x.tick().unwrap()[0]);
        }
        assert_close(
            &cmds,
            &[
                0.0, 0.0, 10.0, 20.0, // A' = (0, 20, 30, 40): row 0 committed (held 0)
                25.0, 30.0, 35.0, 40.0, // A, A, A, B' = committed 40
                170.0, 300.0, 180.0, 60.0, // B', B' (committed 300), C' from 300 toward 60
            ],
        );
    }

    #[test]
    fn inpaint_odd_latency_follows_the_old_buffer_to_the_model_step_boundary() {
        // k = 3, d = 4 at t0 = 6: n_c = 2, the old buffer's commands run through tick t0 + 5
        // although the chunk arrived at t0 + 4, so a policy that ignores the prefix (rows 0, 1
        // here are -50) cannot cause a jump: the ramp 1, 2, 3, ... continues.
        let mut x = exec(ChunkMode::Inpaint, 4, 2, 3);
        x.begin_inference(0).unwrap();
        x.deliver_chunk(&[3.0, 6.0, 9.0, 12.0]).unwrap();
        let mut cmds = Vec::new();
        for _ in 0..6 {
            cmds.push(x.tick().unwrap()[0]);
        }
        let (p, m) = x.begin_inference(4).unwrap();
        assert_eq!(p, &[9.0, 12.0, 12.0, 12.0]);
        assert_eq!(m, &[1.0, 1.0, 0.0, 0.0]);
        x.deliver_chunk(&[-50.0, -50.0, 15.0, 18.0]).unwrap();
        for _ in 0..6 {
            cmds.push(x.tick().unwrap()[0]);
        }
        let expect: Vec<f64> = (1..=12).map(f64::from).collect();
        assert_close(&cmds, &expect);
    }

    #[test]
    fn async_latency_limit_is_rejected_without_changing_state() {
        for mode in [ChunkMode::NaiveAsync, ChunkMode::Inpaint] {
            // Paper timing: limit min(15, 15) * 3 = 45 ticks.
            let mut x = ChunkExecutor::new(
                2,
                ChunkConfig {
                    mode,
                    ..ChunkConfig::default()
                },
            )
            .unwrap();
            x.reset(&[0.0, 0.0]).unwrap();
            assert_eq!(x.max_latency_ticks(), Some(45));
            let e = x.begin_inference(46).unwrap_err();
            assert!(matches!(e, Error::InvalidArgument(_)), "{e}");
            let msg = e.to_string();
            assert!(msg.contains("46 ticks exceeds"), "{msg}");
            assert!(msg.contains("limit of 45 ticks"), "{msg}");
            assert!(x.needs_inference());
            assert_eq!(x.n_inferences(), 0);
            x.begin_inference(45).unwrap();
        }
        // H - E smaller than E: the remainder of the buffer is the bound.
        let x = exec(ChunkMode::NaiveAsync, 10, 8, 3);
        assert_eq!(x.max_latency_ticks(), Some(6));
        // E smaller than H - E: one inference at a time is the bound.
        let x = exec(ChunkMode::Inpaint, 10, 2, 3);
        assert_eq!(x.max_latency_ticks(), Some(6));
    }

    #[test]
    fn chunks_too_large_to_average_are_rejected_by_entry() {
        let mut x = exec(ChunkMode::TemporalEnsemble, 4, 1, 1);
        x.begin_inference(0).unwrap();
        let mut chunk = vec![1.7e308; 4];
        chunk[0] = 0.0;
        let err = x.deliver_chunk(&chunk).unwrap_err().to_string();
        assert!(err.contains("chunk[1, 0]"), "{err}");
        x.deliver_chunk(&[1e300, 1e300, -1e300, 0.0]).unwrap();
        for _ in 0..6 {
            if x.needs_inference() {
                x.begin_inference(0).unwrap();
                x.deliver_chunk(&[1e300; 4]).unwrap();
            }
            assert!(x.tick().unwrap().iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn temporal_ensemble_weights_oldest_most() {
        // H = 3, k = 1, m = 0.5, d = 0: one chunk per tick. Tick t is covered by the chunks
        // started at t - 2, t - 1, t (weights 1, e^-0.5, e^-1, oldest first).
        let mut x = ChunkExecutor::new(
            1,
            ChunkConfig {
                ensemble_m: 0.5,
                ..cfg(ChunkMode::TemporalEnsemble, 3, 1, 1)
            },
        )
        .unwrap();
        x.reset(&[0.0]).unwrap();
        let a = vec![1.0, 2.0, 3.0];
        let b = vec![10.0, 20.0, 30.0];
        let c = vec![100.0, 200.0, 300.0];
        let d = vec![1000.0, 2000.0, 3000.0];
        let plan = [(0, a), (0, b), (0, c), (0, d)];
        let (cmds, starts) = run(&mut x, &plan, 4);
        assert_eq!(starts, vec![0, 1, 2, 3]);
        let w1 = (-0.5f64).exp();
        let w2 = (-1.0f64).exp();
        assert_close(
            &cmds,
            &[
                1.0,
                (2.0 + 10.0 * w1) / (1.0 + w1),
                (3.0 + 20.0 * w1 + 100.0 * w2) / (1.0 + w1 + w2),
                (30.0 + 200.0 * w1 + 1000.0 * w2) / (1.0 + w1 + w2),
            ],
        );
    }

    #[test]
    fn temporal_ensemble_with_latency_and_interpolation() {
        // H = 3, k = 2, m = 0: plain mean. Inferences every 2 ticks with d = 3: chunk A (begun
        // at 0, anchor 0) is usable from tick 3, B (begun at 2, anchor 0) from tick 5.
        let mut x = ChunkExecutor::new(
            1,
            ChunkConfig {
                ensemble_m: 0.0,
                ..cfg(ChunkMode::TemporalEnsemble, 3, 1, 2)
            },
        )
        .unwrap();
        x.reset(&[0.0]).unwrap();
        assert_eq!(x.max_latency_ticks(), Some(4));
        let plan = [
            (3, vec![2.0, 4.0, 6.0]),
            (3, vec![20.0, 40.0, 60.0]),
            (3, vec![0.0, 0.0, 0.0]),
        ];
        let (cmds, starts) = run(&mut x, &plan, 6);
        assert_eq!(starts, vec![0, 2, 4]);
        // Ticks 0..2 hold 0; tick 3: A(3) = 3 + ... A at its tick 3 = lerp(2, 4, 1) = 4;
        // tick 4: A(4) = 5; tick 5: mean(A(5) = 6, B(3) = lerp(20, 40, 1) = 40) = 23.
        assert_close(&cmds, &[0.0, 0.0, 0.0, 4.0, 5.0, 23.0]);
        let e = x.begin_inference(5).unwrap_err();
        assert!(e.to_string().contains("limit of 4 ticks"), "{e}");
    }

    #[test]
    fn temporal_ensemble_requires_exec_horizon_one() {
        let e = ChunkExecutor::new(7, cfg(ChunkMode::TemporalEnsemble, 30, 15, 3)).unwrap_err();
        assert!(e.to_string().contains("exec_horizon must be 1"), "{e}");
    }

    #[test]
    fn late_delivery_takes_effect_at_the_right_tick() {
        let mut x = exec(ChunkMode::NaiveAsync, 6, 3, 1);
        x.begin_inference(2).unwrap();
        assert_eq!(x.tick().unwrap(), &[0.0]);
        assert!(x.awaiting_chunk());
        x.deliver_chunk(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        assert!(!x.awaiting_chunk());
        assert_eq!(x.tick().unwrap(), &[0.0]);
        assert_eq!(x.tick().unwrap(), &[3.0]);
        // A chunk not delivered by its tick is an error, and the clock stays.
        let mut x = exec(ChunkMode::Inpaint, 4, 2, 1);
        x.begin_inference(1).unwrap();
        x.tick().unwrap();
        let e = x.tick().unwrap_err();
        assert!(matches!(e, Error::InvalidState(_)));
        assert!(e.to_string().contains("not delivered by tick 1"), "{e}");
        assert_eq!(x.now(), 1);
        // Same in temporal ensembling.
        let mut x = exec(ChunkMode::TemporalEnsemble, 3, 1, 1);
        x.begin_inference(0).unwrap();
        assert!(x.tick().is_err());
    }

    #[test]
    fn protocol_errors() {
        let mut x = ChunkExecutor::new(1, ChunkConfig::default()).unwrap();
        for e in [
            x.tick().unwrap_err(),
            x.begin_inference(0).unwrap_err(),
            x.deliver_chunk(&[0.0; 30]).unwrap_err(),
        ] {
            assert!(e.to_string().contains("call reset"), "{e}");
        }
        assert!(!x.needs_inference());
        x.reset(&[0.5]).unwrap();
        let e = x.tick().unwrap_err();
        assert!(
            e.to_string().contains("an inference is due at tick 0"),
            "{e}"
        );
        let e = x.deliver_chunk(&[0.0; 30]).unwrap_err();
        assert!(e.to_string().contains("no inference is awaiting"), "{e}");
        x.begin_inference(0).unwrap();
        let e = x.begin_inference(0).unwrap_err();
        assert!(e.to_string().contains("next is due at tick 45"), "{e}");
        let e = x.deliver_chunk(&[0.0; 29]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "chunk: expected 30 values (horizon 30 x dim 1), got 29"
        );
        let mut bad = vec![0.0; 30];
        bad[4] = f64::NAN;
        let e = x.deliver_chunk(&bad).unwrap_err();
        assert_eq!(e, Error::non_finite("chunk[4, 0]"));
        assert!(x.awaiting_chunk());
        x.deliver_chunk(&[1.0; 30]).unwrap();
        assert!(x.reset(&[f64::INFINITY]).is_err());
        assert!(x.reset(&[0.0, 0.0]).is_err());
    }

    #[test]
    fn config_validation() {
        let ok = ChunkConfig::default();
        let bad = [
            ChunkConfig {
                horizon: 0,
                ..ok.clone()
            },
            ChunkConfig {
                horizon: MAX_HORIZON + 1,
                ..ok.clone()
            },
            ChunkConfig {
                interp: 0,
                ..ok.clone()
            },
            ChunkConfig {
                exec_horizon: 0,
                ..ok.clone()
            },
            ChunkConfig {
                exec_horizon: 31,
                ..ok.clone()
            },
            ChunkConfig {
                ensemble_m: -0.1,
                ..ok.clone()
            },
            ChunkConfig {
                ensemble_m: f64::NAN,
                ..ok.clone()
            },
        ];
        for c in bad {
            assert!(ChunkExecutor::new(7, c.clone()).is_err(), "{c:?}");
        }
        assert!(ChunkExecutor::new(0, ok.clone()).is_err());
        assert!(ChunkExecutor::new(MAX_DIM + 1, ok.clone()).is_err());
        assert!(ChunkExecutor::new(14, ok).is_ok());
        assert_eq!(ChunkMode::parse("inpaint").unwrap(), ChunkMode::Inpaint);
        for m in ChunkMode::ALL {
            assert_eq!(ChunkMode::parse(m.as_str()).unwrap(), m);
        }
        assert!(ChunkMode::parse("async").is_err());
    }

    #[test]
    fn reset_forgets_everything() {
        let mut x = exec(ChunkMode::Inpaint, 4, 2, 1);
        run(&mut x, &[(1, vec![5.0; 4]), (1, vec![6.0; 4])], 4);
        x.reset(&[2.0]).unwrap();
        assert_eq!(x.now(), 0);
        assert_eq!(x.n_inferences(), 0);
        assert!(x.needs_inference());
        let (p, _) = x.begin_inference(1).unwrap();
        assert_eq!(p, &[2.0; 4]);
        x.deliver_chunk(&[3.0; 4]).unwrap();
        assert_eq!(x.tick().unwrap(), &[2.0]);
    }

    #[test]
    fn long_runs_with_varying_latencies_stay_consistent() {
        // Every mode, paper timing, latencies cycling over 0..=limit: no error, no gap.
        for mode in ChunkMode::ALL {
            let e = if mode == ChunkMode::TemporalEnsemble {
                1
            } else {
                15
            };
            let mut x = exec(mode, 30, e, 3);
            let limit = x.max_latency_ticks().unwrap_or(60);
            let chunk: Vec<f64> = (0..30).map(|j| j as f64).collect();
            let mut i = 0u64;
            for _ in 0..2_000 {
                if x.needs_inference() {
                    x.begin_inference((i * 7) % (limit + 1)).unwrap();
                    x.deliver_chunk(&chunk).unwrap();
                    i += 1;
                }
                let c = x.tick().unwrap()[0];
                assert!((0.0..=29.0).contains(&c), "{mode:?}: {c}");
            }
            assert!(x.n_inferences() > 10, "{mode:?}");
        }
    }
}
