//! A task's record layout and its config: the named fields of its `params` and `live`
//! vectors, and the ids and constants it is built from (see the parent module).

use crate::error::{Error, Result};
use std::collections::BTreeMap;

/// What a record field holds (its values are `f64` in any case).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A real number.
    Float,
    /// 0.0 or 1.0.
    Bool,
    /// A whole number.
    Int,
}

impl Kind {
    /// One letter: `f`, `b` or `i`.
    pub fn letter(self) -> char {
        match self {
            Kind::Float => 'f',
            Kind::Bool => 'b',
            Kind::Int => 'i',
        }
    }
}

/// One named field of a record vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The name the Python record exposes.
    pub name: &'static str,
    /// First index in the vector.
    pub offset: usize,
    /// Number of values.
    pub len: usize,
    /// What the values are.
    pub kind: Kind,
}

/// The fields of one record vector, laid out contiguously in the order they were added.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Fields {
    fields: Vec<Field>,
    len: usize,
}

impl Fields {
    /// Adds a field and returns its offset.
    pub fn add(&mut self, name: &'static str, len: usize, kind: Kind) -> usize {
        let offset = self.len;
        self.fields.push(Field {
            name,
            offset,
            len,
            kind,
        });
        self.len += len;
        offset
    }

    /// The fields, in order.
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }

    /// Total number of values.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the vector holds no value.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A task's two record vectors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    /// Fixed for the episode (written by the reset).
    pub params: Fields,
    /// Carried from tick to tick (written by the mechanisms).
    pub live: Fields,
}

/// A task's ids and constants by name, as the Python task layer gives them. Every key must be
/// taken exactly once: [`Config::finish`] rejects the ones left over (a misspelt name).
#[derive(Debug, Clone, Default)]
pub struct Config {
    pub(super) values: BTreeMap<String, Vec<f64>>,
}

impl Config {
    /// A config from `(name, values)` pairs.
    pub fn new(values: impl IntoIterator<Item = (String, Vec<f64>)>) -> Config {
        Config {
            values: values.into_iter().collect(),
        }
    }

    fn take(&mut self, key: &str) -> Result<Vec<f64>> {
        let v = self
            .values
            .remove(key)
            .ok_or_else(|| Error::invalid(format!("task config: missing {key:?}")))?;
        if let Some(bad) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::non_finite(format!("task config {key:?}[{bad}]")));
        }
        Ok(v)
    }

    /// `n` real numbers.
    pub fn floats(&mut self, key: &str, n: usize) -> Result<Vec<f64>> {
        let v = self.take(key)?;
        exactly(key, v, n, "values")
    }

    /// Any number of real numbers.
    pub fn float_list(&mut self, key: &str) -> Result<Vec<f64>> {
        self.take(key)
    }

    /// One real number.
    pub fn float(&mut self, key: &str) -> Result<f64> {
        Ok(self.floats(key, 1)?[0])
    }

    /// Any number of ids (non-negative whole numbers).
    pub fn id_list(&mut self, key: &str) -> Result<Vec<usize>> {
        let v = self.take(key)?;
        v.iter()
            .map(|&x| {
                if x >= 0.0 && x.fract() == 0.0 && x < 1e9 {
                    Ok(x as usize)
                } else {
                    Err(Error::invalid(format!(
                        "task config {key:?}: ids must be non-negative whole numbers, got {x}"
                    )))
                }
            })
            .collect()
    }

    /// Exactly `n` ids.
    pub fn ids(&mut self, key: &str, n: usize) -> Result<Vec<usize>> {
        let v = self.id_list(key)?;
        exactly(key, v, n, "ids")
    }

    /// Two ids (a pair of sensors, fingers, sites).
    pub fn id_pair(&mut self, key: &str) -> Result<[usize; 2]> {
        let v = self.ids(key, 2)?;
        Ok([v[0], v[1]])
    }

    /// One id.
    pub fn id(&mut self, key: &str) -> Result<usize> {
        Ok(self.ids(key, 1)?[0])
    }

    /// Rejects the keys no task took.
    pub fn finish(self) -> Result<()> {
        match self.values.keys().next() {
            None => Ok(()),
            Some(k) => Err(Error::invalid(format!("task config: unknown key {k:?}"))),
        }
    }
}

/// `v` if it holds `n` entries, else a shape error naming the key.
fn exactly<T>(key: &str, v: Vec<T>, n: usize, what: &str) -> Result<Vec<T>> {
    if v.len() == n {
        Ok(v)
    } else {
        Err(Error::shape(
            format!("task config {key:?}"),
            format!("{n} {what}"),
            v.len().to_string(),
        ))
    }
}
