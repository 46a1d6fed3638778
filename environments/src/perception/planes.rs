//! Up to three mutually orthogonal planes in a point cloud by RANSAC (Fischler & Bolles 1981),
//! each refined by least squares on its inliers: the faces of a box seen by one camera.

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};

use bomp_rng::SplitMix64;

/// RANSAC settings. The defaults suit a box seen from about 1 m with a 16-bit millimetre depth
/// image: 1 mm quantization and a few mm of pixel-edge mixing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RansacSettings {
    /// Hypotheses per plane.
    pub iterations: usize,
    /// Inlier distance to the plane, m.
    pub threshold: f64,
    /// Smallest plane: this many inliers and at least `min_fraction` of all points.
    pub min_inliers: usize,
    /// See `min_inliers`.
    pub min_fraction: f64,
    /// Largest angle between a later plane and the normal of an earlier one's orthogonal
    /// direction, degrees (a box's faces are at 90°).
    pub orthogonality_deg: f64,
    /// Planes to look for (≤ 3).
    pub max_planes: usize,
    /// Points scored per hypothesis (a fixed subsample; the final inliers use every point).
    pub score_sample: usize,
    /// The random stream's seed: the same seed, the same planes.
    pub seed: u64,
}

impl Default for RansacSettings {
    fn default() -> Self {
        RansacSettings {
            iterations: 200,
            threshold: 0.004,
            min_inliers: 30,
            min_fraction: 0.04,
            orthogonality_deg: 12.0,
            max_planes: 3,
            score_sample: 800,
            seed: 0x5eed,
        }
    }
}

/// A fitted plane `normal · p = offset` with its inliers (indices into the input points).
#[derive(Clone, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// `normal · p` for points on the plane, m.
    pub offset: f64,
    /// The inliers' centroid.
    pub centroid: Point3<f64>,
    /// Indices of the inliers.
    pub inliers: Vec<usize>,
}

/// The least-squares plane of `pts[idx]`: `(normal, centroid)` (smallest principal axis).
fn refine(pts: &[Point3<f64>], idx: &[usize]) -> Option<(Vector3<f64>, Point3<f64>)> {
    if idx.len() < 3 {
        return None;
    }
    let n = idx.len() as f64;
    let c = idx.iter().fold(Vector3::zeros(), |s, &i| s + pts[i].coords) / n;
    let mut cov = Matrix3::zeros();
    for &i in idx {
        let d = pts[i].coords - c;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let k = eig.eigenvalues.imin();
    let normal = eig.eigenvectors.column(k).into_owned();
    (normal.norm() > 0.5).then(|| (normal.normalize(), Point3::from(c)))
}

/// `n` with its components along `earlier` removed, normalized (`None` when nothing is left).
fn orthogonalize(n: &Vector3<f64>, earlier: &[Plane]) -> Option<Vector3<f64>> {
    let mut m = *n;
    for p in earlier {
        m -= p.normal * p.normal.dot(&m);
    }
    (m.norm() > 1e-6).then(|| m.normalize())
}

/// Up to `max_planes` mutually orthogonal planes in `pts`, largest first. Each later plane's
/// normal is made exactly orthogonal to the earlier ones after its least-squares refinement
/// (Gram–Schmidt), so the normals form part of a rotation. Deterministic for a seed.
pub fn fit_orthogonal_planes(pts: &[Point3<f64>], s: &RansacSettings) -> Vec<Plane> {
    let mut rng = SplitMix64(s.seed);
    let mut remaining: Vec<usize> = (0..pts.len())
        .filter(|&i| pts[i].coords.iter().all(|x| x.is_finite()))
        .collect();
    let total = remaining.len();
    let min_count = s
        .min_inliers
        .max((s.min_fraction * total as f64).ceil() as usize);
    let max_cos = (s.orthogonality_deg.to_radians()).sin();
    let mut planes: Vec<Plane> = Vec::new();
    while planes.len() < s.max_planes.min(3) && remaining.len() >= min_count.max(3) {
        let stride = (remaining.len() / s.score_sample.max(1)).max(1);
        let sample: Vec<usize> = remaining.iter().copied().step_by(stride).collect();
        let mut best: Option<(usize, Vector3<f64>, f64)> = None;
        for _ in 0..s.iterations {
            let pick =
                |rng: &mut SplitMix64| remaining[rng.range_inclusive(0, remaining.len() - 1)];
            let (a, b, c) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
            let n = (pts[b] - pts[a]).cross(&(pts[c] - pts[a]));
            if n.norm() < 1e-9 {
                continue;
            }
            let n = n.normalize();
            if planes.iter().any(|p| p.normal.dot(&n).abs() > max_cos) {
                continue;
            }
            let d = n.dot(&pts[a].coords);
            let count = sample
                .iter()
                .filter(|&&i| (n.dot(&pts[i].coords) - d).abs() < s.threshold)
                .count();
            if best.as_ref().is_none_or(|(c0, _, _)| count > *c0) {
                best = Some((count, n, d));
            }
        }
        let Some((_, n, d)) = best else { break };
        let inliers_of = |n: &Vector3<f64>, d: f64| -> Vec<usize> {
            remaining
                .iter()
                .copied()
                .filter(|&i| (n.dot(&pts[i].coords) - d).abs() < s.threshold)
                .collect()
        };
        let mut inl = inliers_of(&n, d);
        // Two rounds of least squares on the inliers, the normal kept orthogonal to the
        // earlier planes.
        let mut plane = None;
        for _ in 0..2 {
            let Some((n_ls, c)) = refine(pts, &inl) else {
                break;
            };
            let Some(n_o) = orthogonalize(&n_ls, &planes) else {
                break;
            };
            let d = n_o.dot(&c.coords);
            inl = inliers_of(&n_o, d);
            plane = Some((n_o, d));
        }
        let Some((normal, offset)) = plane else { break };
        if inl.len() < min_count {
            break;
        }
        let centroid = Point3::from(
            inl.iter()
                .fold(Vector3::zeros(), |acc, &i| acc + pts[i].coords)
                / inl.len() as f64,
        );
        remaining.retain(|i| inl.binary_search(i).is_err());
        planes.push(Plane {
            normal,
            offset,
            centroid,
            inliers: inl,
        });
    }
    planes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_orthogonal_faces_of_a_tilted_box_and_the_same_planes_for_a_seed() {
        // The top (normal tilted 30° about y) and one side of a box, sampled on grids, with a
        // little deterministic noise.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let n_top = Vector3::new(s, 0.0, c);
        let n_side = Vector3::new(c, 0.0, -s);
        let (e_y, mut pts) = (Vector3::y(), Vec::new());
        let mut rng = SplitMix64(3);
        for i in 0..30 {
            for j in 0..20 {
                let noise = 0.001 * (rng.next_f64() - 0.5);
                let p = Vector3::new(0.5, 0.1, -0.6)
                    + n_side * (0.005 * i as f64)
                    + e_y * (0.005 * j as f64)
                    + n_top * noise;
                pts.push(Point3::from(p));
            }
        }
        for i in 0..10 {
            for j in 0..20 {
                let p = Vector3::new(0.5, 0.1, -0.6) - n_top * (0.005 * (i + 1) as f64)
                    + e_y * (0.005 * j as f64);
                pts.push(Point3::from(p));
            }
        }
        let planes = fit_orthogonal_planes(&pts, &RansacSettings::default());
        assert_eq!(planes.len(), 2, "{planes:?}");
        assert!(planes[0].normal.dot(&n_top).abs() > 0.999);
        assert!(planes[1].normal.dot(&n_side).abs() > 0.999);
        assert!(planes[0].normal.dot(&planes[1].normal).abs() < 1e-9);
        assert_eq!(planes[0].inliers.len(), 600);
        assert_eq!(
            fit_orthogonal_planes(&pts, &RansacSettings::default()),
            planes
        );
    }
}
