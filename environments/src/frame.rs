//! A rendered frame's depth and instance images as a pass over their rows.
//!
//! Carving by the instance image ([`crate::carve::target_cells_from_frame`]) needs one pass over
//! the pixels, never the whole image at once. [`InstanceFrame`] is that pass: [`FrameSlices`]
//! serves it from images in memory, [`PngFrame`] straight from the two PNG files beside a scene,
//! one row of each at a time, so a plan read from files holds two rows instead of two images
//! (1.2 MB for a VGA frame, the planner's whole working set before the images were read).

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use crate::depth::{DepthSample, GreyPngRows};
use crate::error::EnvError;

/// What [`InstanceFrame::for_each_row`] calls: `(v, depth_row, instance_row)`.
pub type RowVisitor<'a, D> = dyn FnMut(usize, &[D], &[u16]) + 'a;

/// A depth image with its per-pixel instance ids, of one size, visited row by row.
pub trait InstanceFrame {
    /// The depth sample type (metres as `f64`/`f32`, the PNG's millimetres as `u16`).
    type Depth: DepthSample;

    /// `(width, height)`, pixels.
    fn size(&self) -> (usize, usize);

    /// Calls `f(v, depth_row, instance_row)` for every row `v` from the top, each slice `width`
    /// long.
    ///
    /// # Errors
    /// A frame read from files that cannot be read or decoded.
    fn for_each_row(&self, f: &mut RowVisitor<'_, Self::Depth>) -> Result<(), EnvError>;
}

/// A frame held in memory: row-major images of `width × height` pixels.
#[derive(Clone, Copy, Debug)]
pub struct FrameSlices<'a, D> {
    width: usize,
    height: usize,
    depth: &'a [D],
    instances: &'a [u16],
}

impl<'a, D: DepthSample> FrameSlices<'a, D> {
    /// # Errors
    /// An image whose length is not `width × height` (the message names it).
    pub fn new(
        width: usize,
        height: usize,
        depth: &'a [D],
        instances: &'a [u16],
    ) -> Result<Self, EnvError> {
        let expected = width * height;
        for (what, len) in [("depth", depth.len()), ("instances", instances.len())] {
            if len != expected {
                return Err(EnvError::field(
                    format!("frame.{what}"),
                    format!("has {len} pixels but the frame is {width}x{height} = {expected}"),
                ));
            }
        }
        Ok(FrameSlices {
            width,
            height,
            depth,
            instances,
        })
    }
}

impl<D: DepthSample> InstanceFrame for FrameSlices<'_, D> {
    type Depth = D;

    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn for_each_row(&self, f: &mut RowVisitor<'_, D>) -> Result<(), EnvError> {
        if self.width == 0 {
            return Ok(());
        }
        let rows = self
            .depth
            .chunks_exact(self.width)
            .zip(self.instances.chunks_exact(self.width));
        for (v, (d, i)) in rows.enumerate() {
            f(v, d, i);
        }
        Ok(())
    }
}

/// A frame in two PNG files: 16-bit millimetre depth and 8- or 16-bit instance ids (as
/// `bomp scenes generate` writes them). Opening reads both headers and checks the formats and
/// that the sizes agree; every pass decodes the files again, a row of each at a time.
#[derive(Clone, Debug)]
pub struct PngFrame {
    depth: PathBuf,
    instances: PathBuf,
    width: usize,
    height: usize,
}

fn open_rows(path: &Path, allow_8bit: bool) -> Result<GreyPngRows<BufReader<File>>, EnvError> {
    let f = File::open(path).map_err(|source| EnvError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    GreyPngRows::new(BufReader::new(f), allow_8bit).map_err(|e| in_file(path, e))
}

/// `e` with the file it came from.
fn in_file(path: &Path, e: EnvError) -> EnvError {
    match e {
        EnvError::Png { reason } => EnvError::Png {
            reason: format!("{}: {reason}", path.display()),
        },
        other => other,
    }
}

impl PngFrame {
    /// # Errors
    /// A file that cannot be opened, is not a PNG of the right format, or images of different
    /// sizes.
    pub fn open(depth: &Path, instances: &Path) -> Result<Self, EnvError> {
        let d = open_rows(depth, false)?;
        let i = open_rows(instances, true)?;
        if (d.width(), d.height()) != (i.width(), i.height()) {
            return Err(EnvError::Png {
                reason: format!(
                    "{} is {}x{} pixels but {} is {}x{}",
                    depth.display(),
                    d.width(),
                    d.height(),
                    instances.display(),
                    i.width(),
                    i.height()
                ),
            });
        }
        Ok(PngFrame {
            depth: depth.to_path_buf(),
            instances: instances.to_path_buf(),
            width: d.width(),
            height: d.height(),
        })
    }

    /// The depth image's path.
    pub fn depth_path(&self) -> &Path {
        &self.depth
    }

    /// The instance image's path.
    pub fn instances_path(&self) -> &Path {
        &self.instances
    }

    /// Both images decoded into memory: `(depth_mm, instances)`, row-major.
    ///
    /// # Errors
    /// As [`InstanceFrame::for_each_row`].
    pub fn read(&self) -> Result<(Vec<u16>, Vec<u16>), EnvError> {
        let n = self.width * self.height;
        let (mut depth, mut ids) = (Vec::with_capacity(n), Vec::with_capacity(n));
        self.for_each_row(&mut |_, d, i| {
            depth.extend_from_slice(d);
            ids.extend_from_slice(i);
        })?;
        Ok((depth, ids))
    }
}

impl InstanceFrame for PngFrame {
    type Depth = u16;

    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn for_each_row(&self, f: &mut RowVisitor<'_, u16>) -> Result<(), EnvError> {
        let mut d = open_rows(&self.depth, false)?;
        let mut i = open_rows(&self.instances, true)?;
        if (d.width(), d.height(), i.width(), i.height())
            != (self.width, self.height, self.width, self.height)
        {
            return Err(EnvError::Png {
                reason: format!(
                    "{} or {} changed size since it was opened",
                    self.depth.display(),
                    self.instances.display()
                ),
            });
        }
        let (mut drow, mut irow) = (Vec::with_capacity(self.width), Vec::new());
        for v in 0..self.height {
            let more = d.next_row(&mut drow).map_err(|e| in_file(&self.depth, e))?
                && i.next_row(&mut irow)
                    .map_err(|e| in_file(&self.instances, e))?;
            if !more {
                return Err(EnvError::Png {
                    reason: format!("{} ends early", self.depth.display()),
                });
            }
            f(v, &drow, &irow);
        }
        Ok(())
    }
}
