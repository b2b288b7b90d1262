//! The helpers every section of the settings uses to check and read its keys: [`Section`]
//! (range checks whose errors name the full dotted key), [`KeyError`], and the serde helpers
//! for numbers written in the file in another width (`f32_as_f64`, `usize_as_u32`).
//!
//! A leaf: it imports nothing of the crate but `crate::pretty`'s number format, so that the
//! domain modules (tracker, gesture, zoom, source, ...) check their own parameters without
//! importing `config`, which imports their parameter types.

/// An invalid value, named by its full dotted key (`scroll.smoothing.beta`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct KeyError {
    pub key: String,
    pub message: String,
}

/// One config section (`"tracker"`, `"scroll.inertia"`), for the checks of its keys: errors
/// name the key with the section's prefix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Section(pub &'static str);

impl Section {
    /// The full dotted key of `name` in this section.
    pub fn key(self, name: &str) -> String {
        format!("{}.{name}", self.0)
    }

    /// An error about key `name` of this section.
    pub fn error(self, name: &str, message: impl Into<String>) -> KeyError {
        KeyError {
            key: self.key(name),
            message: message.into(),
        }
    }

    /// Checks that `v`, the value of key `name`, is finite and within `lo..=hi`.
    pub fn range(self, name: &str, v: f64, lo: f64, hi: f64) -> Result<(), KeyError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            let n = crate::pretty::number;
            Err(self.error(
                name,
                format!("{} is out of range (expected {} to {})", n(v), n(lo), n(hi)),
            ))
        }
    }

    /// [`range`](Section::range) for an f32 value, compared and told as its shortest decimal
    /// form (0.1, not 0.10000000149).
    pub fn range_f32(self, name: &str, v: f32, lo: f64, hi: f64) -> Result<(), KeyError> {
        self.range(name, shortest_f64(v), lo, hi)
    }
}

/// An f32 as the f64 with the same shortest decimal form (0.1f32 as 0.1, not 0.10000000149).
pub fn shortest_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// Serde for an f32 setting written as an f64 in the file (`#[serde(with = ...)]`): read as an
/// f64 (rounded to the nearest f32), reported in its shortest decimal form (0.1, not the
/// 0.10000000149 of its widening).
pub mod f32_as_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f32, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(super::shortest_f64(*x))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        Ok(f64::deserialize(d)? as f32)
    }
}

/// Serde for a usize setting written as a u32 in the file (`#[serde(with = ...)]`).
pub mod usize_as_u32 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &usize, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u64(*x as u64)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
        Ok(u32::deserialize(d)? as usize)
    }
}
