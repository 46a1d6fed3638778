//! Shared helpers for the integration tests.
#![allow(dead_code)]

use proptest::test_runner::{Config, FileFailurePersistence, RngAlgorithm, RngSeed};

/// Fixed-seed proptest configuration; failures are persisted to `regressions` (a path from
/// [`regressions!`], under `environments/proptest-regressions/`).
pub fn config(cases: u32, seed: u64, regressions: &'static str) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(regressions))),
        ..Config::default()
    }
}

/// `environments/proptest-regressions/<name>.txt`, absolute.
#[macro_export]
macro_rules! regressions {
    ($name:literal) => {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/proptest-regressions/",
            $name,
            ".txt"
        )
    };
}

/// The crate's seeded generator, for hand-written randomised tests.
#[allow(unused_imports)]
pub use bomp_environments::SplitMix64 as Rng;
