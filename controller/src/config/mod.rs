//! Configuration files read by the controller (TOML), validated with errors that name the file,
//! the key and the allowed range.
//!
//! - [`cpg`]: oscillators, observers, morphing and coupling of the online generator
//!   (`config/gaits/default-cpg.toml`).
//! - [`exact`]: fixed-length number arrays (`[min, max]`) that refuse any other length.

pub mod cpg;
pub mod exact;
