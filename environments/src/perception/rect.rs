//! The minimum-area bounding rectangle of points in a plane: the convex hull (Andrew's monotone
//! chain), then one candidate rectangle per hull edge (a minimum-area rectangle has a side on
//! an edge of the hull; Freeman & Shapira 1975).

/// A rectangle in 2-D: its centre, the unit direction of its longer side, and its side lengths
/// (`length ≥ width`), in the units of the input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect2 {
    /// Centre.
    pub center: [f64; 2],
    /// Unit direction of the longer side.
    pub long_axis: [f64; 2],
    /// The longer side.
    pub length: f64,
    /// The shorter side.
    pub width: f64,
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The convex hull of `points`, counter-clockwise, without collinear points (to rounding).
/// Non-finite points are ignored.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    // Turns smaller than this (relative to the extent squared) count as collinear: rounding.
    let (lo, hi) = (p[0], p[p.len() - 1]);
    let span = (hi[0] - lo[0])
        .abs()
        .max(p.iter().map(|q| (q[1] - lo[1]).abs()).fold(0.0, f64::max));
    let eps = 1e-12 * span * span;
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= eps
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// The minimum-area rectangle enclosing `points`; `None` for fewer than two distinct finite
/// points.
pub fn min_area_rect(points: &[[f64; 2]]) -> Option<Rect2> {
    let hull = convex_hull(points);
    if hull.len() < 2 {
        return None;
    }
    let mut best: Option<(f64, Rect2)> = None;
    for k in 0..hull.len() {
        let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        if len <= 0.0 {
            continue;
        }
        let e = [dx / len, dy / len];
        let n = [-e[1], e[0]];
        let (mut lo_e, mut hi_e, mut lo_n, mut hi_n) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for q in &hull {
            let (pe, pn) = (q[0] * e[0] + q[1] * e[1], q[0] * n[0] + q[1] * n[1]);
            lo_e = lo_e.min(pe);
            hi_e = hi_e.max(pe);
            lo_n = lo_n.min(pn);
            hi_n = hi_n.max(pn);
        }
        let (se, sn) = (hi_e - lo_e, hi_n - lo_n);
        let area = se * sn;
        if best.as_ref().is_none_or(|(a, _)| area < *a) {
            let (ce, cn) = (0.5 * (lo_e + hi_e), 0.5 * (lo_n + hi_n));
            let center = [ce * e[0] + cn * n[0], ce * e[1] + cn * n[1]];
            let (long_axis, length, width) = if se >= sn { (e, se, sn) } else { (n, sn, se) };
            best = Some((
                area,
                Rect2 {
                    center,
                    long_axis,
                    length,
                    width,
                },
            ));
        }
    }
    best.map(|(_, r)| r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_turned_grid_of_points_gives_its_rectangle() {
        let (a, c, s) = (0.4f64, 0.3, -0.2);
        let (ca, sa) = (a.cos(), a.sin());
        let mut pts = Vec::new();
        for i in 0..=20 {
            for j in 0..=10 {
                let (x, y) = (-0.1 + 0.01 * i as f64, -0.05 + 0.01 * j as f64);
                pts.push([c + ca * x - sa * y, s + sa * x + ca * y]);
            }
        }
        let r = min_area_rect(&pts).unwrap();
        assert!(
            (r.length - 0.2).abs() < 1e-9 && (r.width - 0.1).abs() < 1e-9,
            "{r:?}"
        );
        assert!((r.center[0] - c).abs() < 1e-9 && (r.center[1] - s).abs() < 1e-9);
        assert!((r.long_axis[0] * ca + r.long_axis[1] * sa).abs() > 1.0 - 1e-9);
        assert_eq!(convex_hull(&pts).len(), 4);
        assert!(min_area_rect(&[[0.0, 0.0]]).is_none());
        assert!(min_area_rect(&[[f64::NAN, 0.0], [1.0, 1.0]]).is_none());
    }
}
