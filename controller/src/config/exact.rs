//! Fixed-length number arrays in TOML files. Serde reads a TOML array into `[f64; N]` by taking
//! its first `N` numbers and silently ignoring the rest, so `r_knee = [-1.6, 0.0, 1.0]` would load
//! as the limits `[-1.6, 0.0]`. [`Exact`] refuses any other length, and the TOML parser puts the
//! line and column of the array into the error.

use serde::de::{Deserialize, Deserializer, Error, SeqAccess, Visitor};

/// A TOML array of exactly `N` numbers (e.g. `[min, max]` limits: `Exact<2>`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exact<const N: usize>(pub [f64; N]);

struct ExactVisitor<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for ExactVisitor<N> {
    type Value = Exact<N>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "an array of exactly {N} numbers")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Exact<N>, A::Error> {
        let mut out = [0.0; N];
        let mut n = 0usize;
        while let Some(v) = seq.next_element::<f64>()? {
            if n < N {
                out[n] = v;
            }
            n += 1;
        }
        if n != N {
            return Err(A::Error::custom(format!("expected an array of exactly {N} numbers, found {n}")));
        }
        Ok(Exact(out))
    }
}

impl<'de, const N: usize> Deserialize<'de> for Exact<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(ExactVisitor::<N>)
    }
}

/// For `#[serde(deserialize_with = "exact::array")]` on a `[f64; N]` field.
pub fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    Exact::<N>::deserialize(d).map(|e| e.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[derive(serde::Deserialize)]
    struct T {
        limits: BTreeMap<String, Exact<2>>,
    }

    #[test]
    fn only_the_exact_length_loads_and_the_error_has_the_line() {
        let t: T = toml::from_str("[limits]\nknee = [-1.5, 0.3]\n").unwrap();
        assert_eq!(t.limits["knee"], Exact([-1.5, 0.3]));
        for bad in ["[-1.6, 0.0, 1.0]", "[-1.6]", "[]"] {
            let e = toml::from_str::<T>(&format!("[limits]\nhip = [0.0, 1.0]\nknee = {bad}\n")).err().unwrap();
            let m = e.to_string();
            assert!(m.contains("expected an array of exactly 2 numbers") && m.contains("line 3"), "{m}");
        }
    }
}
