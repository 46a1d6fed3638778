//! Writing files so that a reader never sees half of one.

use std::path::Path;

use crate::BompError;

/// Writes `bytes` to `path` through a temporary file and a rename (atomic on one file system).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BompError> {
    let tmp = path.with_extension("tmp");
    let io = |action: &'static str, p: &Path| {
        let p = p.to_path_buf();
        move |source| BompError::Io {
            action,
            path: p,
            source,
        }
    };
    std::fs::write(&tmp, bytes).map_err(io("write", &tmp))?;
    std::fs::rename(&tmp, path).map_err(io("rename", path))
}
