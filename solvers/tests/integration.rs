//! The integration tests, one module per file of `tests/`, built as one test binary (one link of
//! the library instead of one per file). Run one file's tests with `cargo test --release --test
//! integration MODULE::`.

mod api_checks;
mod clarabel_backend;
mod osqp_backend;
mod riccati_backend;
