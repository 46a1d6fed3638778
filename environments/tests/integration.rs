//! The integration tests, one module per file of `tests/`, built as one test binary (one link of
//! the library instead of one per file). Run one file's tests with `cargo test --release --test
//! integration MODULE::`.

#[macro_use]
mod common;
mod capsule_env;
mod carve;
mod cuboid;
mod depth;
mod exact;
mod execute;
mod geometry;
mod heightmap;
mod mesh;
mod perception;
mod rgbd;
mod sim;
