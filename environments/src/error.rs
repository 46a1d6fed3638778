//! The crate's error type: bad input and broken setups (outcomes such as "in collision" are values,
//! never errors).

use std::path::PathBuf;

/// Everything that can go wrong when building an environment from user data.
///
/// Messages name the offending field (with JSON-style paths such as `heightmap.heights[3][7]`) and
/// say what to do about it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// A field holds a value outside its domain (non-finite, non-positive, ragged, empty, ...).
    #[error("invalid {field}: {reason}")]
    InvalidField {
        /// Path of the field, e.g. `heightmap.cell_size` or `camera.fx`.
        field: String,
        /// What is wrong and what is expected.
        reason: String,
    },
    /// A depth image whose pixel count does not match the camera.
    #[error(
        "depth image has {got} pixels but the camera is {width}x{height} = {expected}; \
         pass a row-major image of the camera's size"
    )]
    DepthImageSize {
        /// Number of pixels passed.
        got: usize,
        /// `width * height` of the camera.
        expected: usize,
        /// Camera width in pixels.
        width: usize,
        /// Camera height in pixels.
        height: usize,
    },
    /// An invalid depth pixel was found while the policy is [`crate::InvalidDepthPolicy::Error`].
    #[error(
        "depth pixel (u={u}, v={v}) is invalid ({value}); use InvalidDepthPolicy::Skip to ignore such pixels"
    )]
    InvalidDepthPixel {
        /// Pixel column.
        u: usize,
        /// Pixel row.
        v: usize,
        /// The raw value, in metres.
        value: f64,
    },
    /// A height-map cell received no valid depth sample while the policy is
    /// [`crate::EmptyCellPolicy::Error`], or no cell received any sample at all.
    #[error("{reason}")]
    NoDepthData {
        /// Which cell(s) and what to do.
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("cannot access {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A PNG could not be decoded or encoded, or is not a 16-bit greyscale depth image.
    #[error("depth PNG: {reason}")]
    Png {
        /// What went wrong.
        reason: String,
    },
    /// A JSON document could not be parsed.
    #[error("JSON: {source}")]
    Json {
        /// The parser's error (with line and column).
        #[from]
        source: serde_json::Error,
    },
    /// A mesh file (OBJ or STL) could not be parsed.
    #[error("mesh file line {line}: {reason}")]
    MeshParse {
        /// 1-based line number (0 for binary formats).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// parry refused a shape (for example a triangle mesh without triangles).
    #[error("geometry: {reason}")]
    Geometry {
        /// What parry reported.
        reason: String,
    },
}

impl EnvError {
    /// Shorthand for [`EnvError::InvalidField`].
    pub(crate) fn field(field: impl Into<String>, reason: impl Into<String>) -> Self {
        EnvError::InvalidField {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Checks that every component is finite.
pub(crate) fn check_finite(field: &str, values: &[f64]) -> Result<(), EnvError> {
    if let Some(v) = values.iter().find(|v| !v.is_finite()) {
        return Err(EnvError::field(
            field,
            format!("must be finite, got {v} in {values:?}"),
        ));
    }
    Ok(())
}

/// Checks that every component is finite and strictly positive.
pub(crate) fn check_positive(field: &str, values: &[f64]) -> Result<(), EnvError> {
    check_finite(field, values)?;
    if let Some(v) = values.iter().find(|v| **v <= 0.0) {
        return Err(EnvError::field(
            field,
            format!("must be > 0, got {v} in {values:?}"),
        ));
    }
    Ok(())
}
