//! Simulated inference latency: in seconds at the interface, control ticks inside.
//!
//! A [`LatencyModel`] gives the latency of each inference in seconds, either fixed or drawn
//! from a distribution with its own seeded generator, so a run replays exactly; it never reads
//! the clock. [`seconds_to_ticks`] converts once, as the paper does: `d = ceil(delta / dt)`,
//! with a tolerance of `1e-9` relative so that exact multiples stay exact (0.2 s at 60 Hz is
//! 12 ticks, although `0.2 / (1 / 60)` is `12.000000000000002` in floating point).
//!
//! Distributions (all in seconds, bounds `0 <= lo <= hi`, finite):
//!
//! * `fixed(s)`: always `s`; draws no random numbers.
//! * `uniform(lo, hi)`: uniform on `[lo, hi)` (`lo` when `lo == hi`).
//! * `normal(mean, std, lo, hi)`: Gaussian, then *clipped* into `[lo, hi]` (values outside are
//!   set to the nearer bound, not redrawn, so every sample costs the same two draws).
//! * `lognormal(median, sigma, lo, hi)`: `median * exp(sigma * z)`, `z` standard normal,
//!   clipped into `[lo, hi]` (right-skewed, like real inference times).
//!
//! The generator is SplitMix64 (Steele, Lea and Flood, 2014), implemented here: a 64-bit
//! counter advanced by the golden-ratio increment and passed through a bijective mixer. A
//! uniform `f64` in `[0, 1)` is the top 53 bits of one output times `2^-53`; a standard normal
//! is Box-Muller's cosine branch of two uniforms (`sqrt(-2 ln(1 - u1)) * cos(2 pi u2)`).

use crate::error::{Error, Result};

/// Largest latency [`seconds_to_ticks`] accepts, in ticks (far beyond any real use).
pub const MAX_LATENCY_TICKS: u64 = 1 << 40;

/// SplitMix64 pseudo-random generator (see the module documentation).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator whose first output depends on `seed` only.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box-Muller, cosine branch; two uniforms per value).
    pub fn next_normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64(); // (0, 1]: ln is finite
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The distribution of a [`LatencyModel`] (seconds).
#[derive(Debug, Clone, PartialEq)]
pub enum LatencyDist {
    /// Always this value.
    Fixed(f64),
    /// Uniform on `[lo, hi)`.
    Uniform {
        /// Lower bound (s).
        lo: f64,
        /// Upper bound (s).
        hi: f64,
    },
    /// Gaussian clipped into `[lo, hi]`.
    Normal {
        /// Mean (s).
        mean: f64,
        /// Standard deviation (s).
        std: f64,
        /// Lower clip (s).
        lo: f64,
        /// Upper clip (s).
        hi: f64,
    },
    /// `median * exp(sigma * z)` clipped into `[lo, hi]`.
    LogNormal {
        /// Median (s), > 0.
        median: f64,
        /// Log-space standard deviation.
        sigma: f64,
        /// Lower clip (s).
        lo: f64,
        /// Upper clip (s).
        hi: f64,
    },
}

impl LatencyDist {
    /// The distribution's name: `"fixed"`, `"uniform"`, `"normal"` or `"lognormal"`.
    pub fn kind(&self) -> &'static str {
        match self {
            LatencyDist::Fixed(_) => "fixed",
            LatencyDist::Uniform { .. } => "uniform",
            LatencyDist::Normal { .. } => "normal",
            LatencyDist::LogNormal { .. } => "lognormal",
        }
    }

    /// The parameters in declaration order (e.g. `[mean, std, lo, hi]`).
    pub fn params(&self) -> Vec<f64> {
        match *self {
            LatencyDist::Fixed(s) => vec![s],
            LatencyDist::Uniform { lo, hi } => vec![lo, hi],
            LatencyDist::Normal { mean, std, lo, hi } => vec![mean, std, lo, hi],
            LatencyDist::LogNormal {
                median,
                sigma,
                lo,
                hi,
            } => vec![median, sigma, lo, hi],
        }
    }

    fn validate(&self) -> Result<()> {
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(Error::non_finite(format!("{}: {name}", self.kind())))
            }
        };
        let non_negative = |name: &str, v: f64| {
            finite(name, v)?;
            if v < 0.0 {
                Err(Error::invalid(format!(
                    "{}: {name} must be >= 0 seconds, got {v}",
                    self.kind()
                )))
            } else {
                Ok(())
            }
        };
        let bounds = |lo: f64, hi: f64| {
            non_negative("lo", lo)?;
            non_negative("hi", hi)?;
            if lo > hi {
                Err(Error::invalid(format!(
                    "{}: lo ({lo}) must be <= hi ({hi})",
                    self.kind()
                )))
            } else {
                Ok(())
            }
        };
        match *self {
            LatencyDist::Fixed(s) => non_negative("seconds", s),
            LatencyDist::Uniform { lo, hi } => bounds(lo, hi),
            LatencyDist::Normal { mean, std, lo, hi } => {
                finite("mean", mean)?;
                non_negative("std", std)?;
                bounds(lo, hi)
            }
            LatencyDist::LogNormal {
                median,
                sigma,
                lo,
                hi,
            } => {
                finite("median", median)?;
                if median <= 0.0 {
                    return Err(Error::invalid(format!(
                        "lognormal: median must be > 0 seconds, got {median}"
                    )));
                }
                non_negative("sigma", sigma)?;
                bounds(lo, hi)
            }
        }
    }
}

/// Per-inference latency in seconds: fixed or seeded random (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyModel {
    dist: LatencyDist,
    seed: u64,
    rng: SplitMix64,
}

impl LatencyModel {
    /// A model of `dist` with generator seed `seed` (validated: finite, non-negative bounds).
    pub fn new(dist: LatencyDist, seed: u64) -> Result<Self> {
        dist.validate()?;
        Ok(LatencyModel {
            dist,
            seed,
            rng: SplitMix64::new(seed),
        })
    }

    /// The distribution.
    pub fn dist(&self) -> &LatencyDist {
        &self.dist
    }

    /// The seed of the last [`LatencyModel::new`] / [`LatencyModel::reseed`].
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Restarts the generator from `seed`: the same seed replays the same latencies.
    pub fn reseed(&mut self, seed: u64) {
        self.seed = seed;
        self.rng = SplitMix64::new(seed);
    }

    /// The next latency in seconds (`>= 0`, finite).
    pub fn sample(&mut self) -> f64 {
        match self.dist {
            LatencyDist::Fixed(s) => s,
            LatencyDist::Uniform { lo, hi } => lo + (hi - lo) * self.rng.next_f64(),
            LatencyDist::Normal { mean, std, lo, hi } => {
                (mean + std * self.rng.next_normal()).clamp(lo, hi)
            }
            LatencyDist::LogNormal {
                median,
                sigma,
                lo,
                hi,
            } => {
                let v = median * (sigma * self.rng.next_normal()).exp();
                // exp may overflow to inf for absurd sigma; clamp keeps it finite.
                if v.is_nan() {
                    hi
                } else {
                    v.clamp(lo, hi)
                }
            }
        }
    }

    /// The next latency converted to control ticks of `dt` seconds ([`seconds_to_ticks`]).
    pub fn sample_ticks(&mut self, dt: f64) -> Result<u64> {
        check_dt(dt)?;
        let s = self.sample();
        seconds_to_ticks(s, dt)
    }
}

fn check_dt(dt: f64) -> Result<()> {
    if !dt.is_finite() || dt <= 0.0 {
        return Err(Error::invalid(format!(
            "dt: the control period must be finite and > 0 seconds, got {dt}"
        )));
    }
    Ok(())
}

/// Latency `seconds` as control ticks of `dt` seconds: `ceil(seconds / dt)`, where a quotient
/// within `1e-9` (relative, at least absolute `1e-9`) of an integer counts as that integer.
///
/// Errors: `seconds` negative or not finite, `dt` not finite and positive, or a result above
/// [`MAX_LATENCY_TICKS`].
pub fn seconds_to_ticks(seconds: f64, dt: f64) -> Result<u64> {
    check_dt(dt)?;
    if !seconds.is_finite() {
        return Err(Error::non_finite("latency seconds"));
    }
    if seconds < 0.0 {
        return Err(Error::invalid(format!(
            "latency: must be >= 0 seconds, got {seconds}"
        )));
    }
    let x = seconds / dt;
    if x > MAX_LATENCY_TICKS as f64 {
        return Err(Error::invalid(format!(
            "latency: {seconds} s is more than {MAX_LATENCY_TICKS} ticks of {dt} s"
        )));
    }
    let r = x.round();
    let ticks = if (x - r).abs() <= 1e-9 * r.max(1.0) {
        r
    } else {
        x.ceil()
    };
    Ok(ticks as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1.0 / 60.0;

    #[test]
    fn splitmix64_reference_outputs() {
        // Published reference values of SplitMix64 for seed 1234567.
        let mut g = SplitMix64::new(1234567);
        let got: Vec<u64> = (0..5).map(|_| g.next_u64()).collect();
        assert_eq!(
            got,
            vec![
                6457827717110365317,
                3203168211198807973,
                9817491932198370423,
                4593380528125082431,
                16408922859458223821,
            ]
        );
    }

    #[test]
    fn ceil_conversion_keeps_exact_multiples() {
        assert_eq!(seconds_to_ticks(0.0, DT).unwrap(), 0);
        assert_eq!(seconds_to_ticks(0.1, DT).unwrap(), 6);
        assert_eq!(seconds_to_ticks(0.2, DT).unwrap(), 12);
        assert_eq!(seconds_to_ticks(0.3, DT).unwrap(), 18);
        assert_eq!(seconds_to_ticks(0.4, DT).unwrap(), 24);
        assert_eq!(seconds_to_ticks(0.75, DT).unwrap(), 45);
        assert_eq!(seconds_to_ticks(0.201, DT).unwrap(), 13);
        assert_eq!(seconds_to_ticks(1e-6, DT).unwrap(), 1);
        assert_eq!(seconds_to_ticks(0.0166, DT).unwrap(), 1);
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            assert!(seconds_to_ticks(bad, DT).is_err(), "{bad}");
        }
        for bad_dt in [0.0, -1.0, f64::NAN] {
            assert!(seconds_to_ticks(0.1, bad_dt).is_err(), "{bad_dt}");
        }
        assert!(seconds_to_ticks(1e30, DT).is_err());
    }

    #[test]
    fn fixed_is_fixed_and_draws_nothing() {
        let mut m = LatencyModel::new(LatencyDist::Fixed(0.2), 3).unwrap();
        for _ in 0..5 {
            assert_eq!(m.sample(), 0.2);
            assert_eq!(m.sample_ticks(DT).unwrap(), 12);
        }
        assert_eq!(m.rng, SplitMix64::new(3));
    }

    #[test]
    fn seeded_draws_replay_and_respect_bounds() {
        let dists = [
            LatencyDist::Uniform { lo: 0.1, hi: 0.3 },
            LatencyDist::Normal {
                mean: 0.2,
                std: 0.05,
                lo: 0.1,
                hi: 0.3,
            },
            LatencyDist::LogNormal {
                median: 0.2,
                sigma: 0.3,
                lo: 0.05,
                hi: 0.4,
            },
        ];
        for dist in dists {
            let (lo, hi) = match dist {
                LatencyDist::Uniform { lo, hi } => (lo, hi),
                LatencyDist::Normal { lo, hi, .. } | LatencyDist::LogNormal { lo, hi, .. } => {
                    (lo, hi)
                }
                LatencyDist::Fixed(_) => unreachable!(),
            };
            let mut a = LatencyModel::new(dist.clone(), 7).unwrap();
            let mut b = LatencyModel::new(dist.clone(), 7).unwrap();
            let mut c = LatencyModel::new(dist.clone(), 8).unwrap();
            let xa: Vec<f64> = (0..2000).map(|_| a.sample()).collect();
            let xb: Vec<f64> = (0..2000).map(|_| b.sample()).collect();
            let xc: Vec<f64> = (0..2000).map(|_| c.sample()).collect();
            assert_eq!(xa, xb);
            assert_ne!(xa, xc);
            assert!(xa.iter().all(|&v| (lo..=hi).contains(&v)));
            let mean = xa.iter().sum::<f64>() / xa.len() as f64;
            assert!((mean - 0.2).abs() < 0.01, "{}: mean {mean}", dist.kind());
            a.reseed(7);
            assert_eq!(a.sample(), xa[0]);
        }
        // The normal's spread is the requested one when clipping is far away.
        let mut m = LatencyModel::new(
            LatencyDist::Normal {
                mean: 1.0,
                std: 0.1,
                lo: 0.0,
                hi: 2.0,
            },
            1,
        )
        .unwrap();
        let xs: Vec<f64> = (0..20_000).map(|_| m.sample()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!((mean - 1.0).abs() < 0.003, "{mean}");
        assert!((var.sqrt() - 0.1).abs() < 0.003, "{}", var.sqrt());
    }

    #[test]
    fn invalid_parameters() {
        let bad = [
            LatencyDist::Fixed(-0.1),
            LatencyDist::Fixed(f64::NAN),
            LatencyDist::Uniform { lo: 0.3, hi: 0.1 },
            LatencyDist::Uniform { lo: -0.1, hi: 0.1 },
            LatencyDist::Normal {
                mean: 0.2,
                std: -1.0,
                lo: 0.0,
                hi: 1.0,
            },
            LatencyDist::LogNormal {
                median: 0.0,
                sigma: 0.1,
                lo: 0.0,
                hi: 1.0,
            },
            LatencyDist::Uniform {
                lo: 0.0,
                hi: f64::INFINITY,
            },
        ];
        for d in bad {
            assert!(LatencyModel::new(d.clone(), 0).is_err(), "{d:?}");
        }
        let mut m = LatencyModel::new(LatencyDist::Fixed(0.1), 0).unwrap();
        assert!(m.sample_ticks(0.0).is_err());
        assert_eq!(m.dist().kind(), "fixed");
        assert_eq!(m.dist().params(), vec![0.1]);
    }
}
