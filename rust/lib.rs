//! Rust core of `ec2c_gym` (compiled to `ec2c_gym._core`).
//!
//! Task-space robot stack and observation I/O, pure Rust: kinematics and IK of the arm
//! ([`kinematics`]), the 7-D pose and mismatch ([`pose`]), observation histories ([`io`]) and the
//! per-step command/observe stack ([`stack`]) and its batch over N environments ([`batch`]), the action-chunk executor ([`chunking`]) and the
//! simulated inference latency ([`latency`]). Python bindings live behind the `python` feature.

pub mod batch;
pub mod chunking;
pub mod error;
pub mod io;
pub mod kinematics;
pub mod latency;
pub mod pose;
pub mod stack;
pub mod tasks;

#[cfg(test)]
mod proptests;

#[cfg(feature = "python")]
mod bindings;

pub use error::{Error, Result};
