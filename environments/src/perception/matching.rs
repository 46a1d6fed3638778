//! Matching the seen faces against the known box sizes, and the box pose that follows.
//!
//! The seen faces fix the box's axes: the first face's normal, the second's (orthogonal by
//! construction), or the first face's rectangle's long side when only one face is seen. Each
//! face measures the box along its two in-plane axes. A candidate is a known size with an
//! assignment of its three edges to the axes; its error sums, over the faces, the relative
//! edge-length error `(|l₁ − a| + |l₂ − b|) / (a + b)` and the relative area error
//! `|l₁l₂ − ab| / ab` (the paper matches face areas and edge lengths). The smallest error wins;
//! ties (within [`TIE`]) go to the larger box, as in the paper.

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};

use super::PerceptionError;

/// The six ways to lay a box's three edges along three axes.
pub const PERMUTATIONS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [0, 2, 1],
    [1, 0, 2],
    [1, 2, 0],
    [2, 0, 1],
    [2, 1, 0],
];

/// Errors closer than this are a tie (the larger box wins).
pub const TIE: f64 = 1e-3;

/// One seen face: its outward unit normal, the plane offset (`normal · p` on it), and its
/// extents along two in-plane axes (`axes[k]`, unit, world), each as `(min, max)` of the
/// projections of its points, m.
#[derive(Clone, Debug, PartialEq)]
pub struct SeenFace {
    /// Outward unit normal (toward the camera).
    pub normal: Vector3<f64>,
    /// `normal · p` on the face, m.
    pub offset: f64,
    /// Extents `(min, max)` along each of the other two box axes, keyed by axis index (0–2) in
    /// the frame of the box rotation ([`BoxFit::rotation`]).
    pub extents: [(usize, f64, f64); 2],
    /// Inlier count.
    pub inliers: usize,
}

/// The matched box: its size (along its own x, y, z), world pose, error and faces.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxFit {
    /// Edge lengths along the box's own axes, m (a known size, reordered to the axes).
    pub size: [f64; 3],
    /// Box centre, world, m.
    pub position: Point3<f64>,
    /// Orientation (box frame → world).
    pub rotation: UnitQuaternion<f64>,
    /// The matching error (see the [module docs](self)), summed over the faces.
    pub error: f64,
}

/// The error of a face measured `(l1, l2)` against box edges `(a, b)` (in that order).
pub fn face_error(l1: f64, l2: f64, a: f64, b: f64) -> f64 {
    ((l1 - a).abs() + (l2 - b).abs()) / (a + b) + (l1 * l2 - a * b).abs() / (a * b)
}

/// The best known size for faces seen along `axes` (rows: the three world unit axes of the
/// box, `axes[k]` being face normals for the faces' `normal_axis`). `faces[f].0` is the index of
/// the axis that is face `f`'s normal. Returns `(size index, permutation)` where `perm[k]` is the
/// index into the size of the edge along axis `k`, and the error.
///
/// # Errors
/// No size whose error is below `max_error`.
pub fn best_size(
    faces: &[(usize, &SeenFace)],
    sizes: &[[f64; 3]],
    max_error: f64,
) -> Result<(usize, [usize; 3], f64), PerceptionError> {
    best_size_where(faces, sizes, max_error, &|_, _| true)
}

/// [`best_size`] over the candidates `(size index, permutation)` that `accept` lets through.
///
/// # Errors
/// See [`best_size`].
pub fn best_size_where(
    faces: &[(usize, &SeenFace)],
    sizes: &[[f64; 3]],
    max_error: f64,
    accept: &dyn Fn(usize, [usize; 3]) -> bool,
) -> Result<(usize, [usize; 3], f64), PerceptionError> {
    let mut best: Option<(usize, [usize; 3], f64)> = None;
    for (si, s) in sizes.iter().enumerate() {
        for perm in PERMUTATIONS {
            let mut err = 0.0;
            for (_, f) in faces {
                let [(a0, lo0, hi0), (a1, lo1, hi1)] = f.extents;
                err += face_error(hi0 - lo0, hi1 - lo1, s[perm[a0]], s[perm[a1]]);
            }
            if !accept(si, perm) {
                continue;
            }
            let vol = |k: usize| sizes[k].iter().product::<f64>();
            let better = match &best {
                None => true,
                Some((bk, _, be)) => {
                    err < be - TIE || ((err - be).abs() <= TIE && vol(si) > vol(*bk))
                }
            };
            if better {
                best = Some((si, perm, err));
            }
        }
    }
    let seen: Vec<String> = faces
        .iter()
        .map(|(_, f)| {
            let [(_, lo0, hi0), (_, lo1, hi1)] = f.extents;
            format!("{:.3} x {:.3} m", hi0 - lo0, hi1 - lo1)
        })
        .collect();
    match best {
        Some(b) if b.2 <= max_error => Ok(b),
        Some(b) => Err(PerceptionError::NoSizeFits {
            faces: seen.join(", "),
            best_error: b.2,
            max_error,
        }),
        None => Err(PerceptionError::NoSizeFits {
            faces: seen.join(", "),
            best_error: f64::INFINITY,
            max_error,
        }),
    }
}

/// The box from its axes (orthonormal, world), the faces (each with the axis index of its
/// normal) and the known sizes: size, then the centre — along a face normal from the face's
/// plane (`offset − edge/2`, the face is the box's outer surface), along any other axis the middle
/// of the widest extent seen along it.
///
/// A face that is mostly hidden (a neighbour over it) or that belongs to a neighbour (a mask
/// grown across a flush edge) spoils the match. So every subset of the faces that keeps the
/// first (largest) one is tried; the score is the mean error per face used plus
/// [`DROP_PENALTY`] per face left out, and the best subset within `max_error` gives the size.
/// The centre uses that subset's faces, and a left-out face's plane only for an axis nothing
/// else fixes.
///
/// # Errors
/// See [`best_size`].
pub fn fit_box(
    axes: [Vector3<f64>; 3],
    faces: &[(usize, SeenFace)],
    sizes: &[[f64; 3]],
    max_error: f64,
    plausible: &dyn Fn(&BoxFit) -> bool,
) -> Result<BoxFit, PerceptionError> {
    let n = faces.len();
    let mut best: Option<(f64, usize, [usize; 3], f64, u32)> = None;
    let mut first_err = None;
    for subset in 1u32..(1 << n) {
        if subset & 1 == 0 {
            continue;
        }
        let refs: Vec<(usize, &SeenFace)> = (0..n)
            .filter(|i| subset & (1 << i) != 0)
            .map(|i| (faces[i].0, &faces[i].1))
            .collect();
        let accept = |si: usize, perm: [usize; 3]| {
            let size = [sizes[si][perm[0]], sizes[si][perm[1]], sizes[si][perm[2]]];
            place(&axes, faces, subset, size, 0.0).is_ok_and(|b| plausible(&b))
        };
        match best_size_where(&refs, sizes, max_error, &accept) {
            Ok((si, perm, err)) => {
                let used = refs.len();
                let score = err / used as f64 + DROP_PENALTY * (n - used) as f64;
                if best.as_ref().is_none_or(|b| score < b.0) {
                    best = Some((score, si, perm, err, subset));
                }
            }
            Err(e) => {
                if subset == (1 << n) - 1 || first_err.is_none() {
                    first_err = Some(e);
                }
            }
        }
    }
    let Some((_, si, perm, error, subset)) = best else {
        return Err(first_err.unwrap_or_else(|| PerceptionError::NoPlane("no faces".into())));
    };
    let size = [sizes[si][perm[0]], sizes[si][perm[1]], sizes[si][perm[2]]];
    place(&axes, faces, subset, size, error)
}

/// The box of `size` placed by the faces in `subset` (see [`fit_box`]).
fn place(
    axes: &[Vector3<f64>; 3],
    faces: &[(usize, SeenFace)],
    subset: u32,
    size: [f64; 3],
    error: f64,
) -> Result<BoxFit, PerceptionError> {
    let mut coord = [f64::NAN; 3];
    let mut widest = [f64::NEG_INFINITY; 3];
    for (i, (k, f)) in faces.iter().enumerate() {
        if subset & (1 << i) == 0 {
            continue;
        }
        coord[*k] = f.offset - 0.5 * size[*k];
        widest[*k] = f64::INFINITY; // the plane wins over any extent
        for (a, lo, hi) in f.extents {
            if hi - lo > widest[a] {
                widest[a] = hi - lo;
                coord[a] = 0.5 * (lo + hi);
            }
        }
    }
    for (k, f) in faces {
        if !coord[*k].is_finite() {
            coord[*k] = f.offset - 0.5 * size[*k];
        }
    }
    if coord.iter().any(|c| !c.is_finite()) {
        return Err(PerceptionError::NoPlane(
            "the faces seen do not fix every axis of the box".into(),
        ));
    }
    let position = Point3::from(axes[0] * coord[0] + axes[1] * coord[1] + axes[2] * coord[2]);
    let mut m = Matrix3::from_columns(axes);
    if m.determinant() < 0.0 {
        // A right-handed frame: flip the axis no face is normal to, else the last (a centred
        // box is symmetric under the reflection, so the fit is the same box).
        let k = (0..3)
            .find(|k| faces.iter().all(|(fk, _)| fk != k))
            .unwrap_or(2);
        m.set_column(k, &(-axes[k]));
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    Ok(BoxFit {
        size,
        position,
        rotation,
        error,
    })
}

/// The score added per seen face left out of the size match (see [`fit_box`]).
pub const DROP_PENALTY: f64 = 0.1;

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: [[f64; 3]; 4] = [
        [0.1016, 0.1016, 0.0508],
        [0.1524, 0.1016, 0.0762],
        [0.1778, 0.127, 0.0508],
        [0.2286, 0.1524, 0.0762],
    ];

    fn face(normal_axis: usize, l: [(usize, f64); 2]) -> (usize, SeenFace) {
        (
            normal_axis,
            SeenFace {
                normal: Vector3::z(),
                offset: 0.0,
                extents: [(l[0].0, 0.0, l[0].1), (l[1].0, 0.0, l[1].1)],
                inliers: 100,
            },
        )
    }

    #[test]
    fn a_face_that_fits_two_sizes_picks_the_larger_and_one_that_fits_none_is_an_error() {
        // 6 x 3 in: a face of both 6x4x3 and 9x6x3.
        let f = face(2, [(0, 0.1524), (1, 0.0762)]);
        let (si, _, err) = best_size(&[(f.0, &f.1)], &PAPER, 0.3).unwrap();
        assert_eq!(si, 3, "the larger of the two");
        assert!(err < 1e-12);
        // The 4x4 face fits only the smallest box.
        let f = face(2, [(0, 0.1016), (1, 0.1016)]);
        assert_eq!(best_size(&[(f.0, &f.1)], &PAPER, 0.3).unwrap().0, 0);
        // 40 x 30 cm fits nothing.
        let f = face(2, [(0, 0.40), (1, 0.30)]);
        let e = best_size(&[(f.0, &f.1)], &PAPER, 0.3).unwrap_err();
        assert!(e.to_string().contains("0.400 x 0.300"), "{e}");
    }

    #[test]
    fn a_top_face_gives_the_centre_half_the_depth_below_it() {
        let (mut f, n) = (face(2, [(0, 0.2286), (1, 0.1524)]), Vector3::z());
        f.1.offset = -0.5;
        f.1.extents = [(0, 0.3, 0.3 + 0.2286), (1, -0.1, -0.1 + 0.1524)];
        let b = fit_box([Vector3::x(), Vector3::y(), n], &[f], &PAPER, 0.3, &|_| {
            true
        })
        .unwrap();
        assert_eq!(b.size, [0.2286, 0.1524, 0.0762]);
        let c = Point3::new(0.3 + 0.1143, -0.1 + 0.0762, -0.5 - 0.0381);
        assert!((b.position - c).norm() < 1e-12, "{:?}", b.position);
        assert!(b.rotation.angle() < 1e-12);
    }
}
