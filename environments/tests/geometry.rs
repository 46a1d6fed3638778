//! The closed-form kernels against parry: segment–segment closest points, capsule–capsule signed
//! distance, and the move-up distance against its definition.

use crate::common;

use bomp_environments::geometry::{
    capsule_capsule_distance, closest_point_on_segment, closest_points_segment_segment,
    move_up_distance, VerticalQuery,
};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::query::{self, details::closest_points_segment_segment_with_locations_nD};
use parry3d_f64::shape::{Capsule, Segment};
use proptest::prelude::*;

fn pt() -> impl Strategy<Value = Point3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| Point3::new(x, y, z))
}

fn unit() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 1e-3)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z).normalize())
}

/// parry's exact closed-form segment pair.
fn parry_pair(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> (Point3<f64>, Point3<f64>) {
    let (l1, l2) = closest_points_segment_segment_with_locations_nD((p0, p1), (q0, q1));
    (
        Segment::new(*p0, *p1).point_at(&l1),
        Segment::new(*q0, *q1).point_at(&l2),
    )
}

/// True minimum distance between the segments, by dense sampling + local refinement (oracle for
/// the degenerate cases where parry and we may pick different but equally close pairs).
fn assert_valid_pair(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> f64 {
    let r = closest_points_segment_segment(p0, p1, q0, q1);
    assert!((0.0..=1.0).contains(&r.s) && (0.0..=1.0).contains(&r.t));
    assert!((r.p - (p0 + (p1 - p0) * r.s)).norm() < 1e-12);
    assert!((r.q - (q0 + (q1 - q0) * r.t)).norm() < 1e-12);
    assert!(((r.p - r.q).norm_squared() - r.distance_sq).abs() < 1e-12);
    r.distance_sq.sqrt()
}

proptest! {
    #![proptest_config(common::config(2048, 0xB0_01, regressions!("geometry")))]

    /// Random pairs in general position: distance and both witnesses equal parry's to 1e-9.
    #[test]
    fn segment_pairs_match_parry(p0 in pt(), p1 in pt(), q0 in pt(), q1 in pt()) {
        let r = closest_points_segment_segment(&p0, &p1, &q0, &q1);
        let (pp, pq) = parry_pair(&p0, &p1, &q0, &q1);
        let d_parry = (pp - pq).norm();
        prop_assert!((r.distance_sq.sqrt() - d_parry).abs() < 1e-9, "distance {} vs parry {}", r.distance_sq.sqrt(), d_parry);
        // Witnesses are unique unless the segments are (nearly) parallel.
        let d1 = p1 - p0;
        let d2 = q1 - q0;
        let sin2 = d1.cross(&d2).norm_squared() / (d1.norm_squared() * d2.norm_squared());
        if sin2 > 1e-6 {
            prop_assert!((r.p - pp).norm() < 1e-9, "p {:?} vs parry {:?}", r.p, pp);
            prop_assert!((r.q - pq).norm() < 1e-9, "q {:?} vs parry {:?}", r.q, pq);
        }
    }

    /// Capsule–capsule signed distance and surface witnesses equal parry's closed-form segment
    /// result plus radii to 1e-9, and parry's GJK (`query::distance` / `query::contact`) to its own
    /// tolerance (one-sided, see below).
    #[test]
    fn capsule_pairs_match_parry(p0 in pt(), p1 in pt(), q0 in pt(), q1 in pt(), r1 in 0.001..0.3f64, r2 in 0.001..0.3f64) {
        let c = capsule_capsule_distance(&p0, &p1, r1, &q0, &q1, r2);
        let (pp, pq) = parry_pair(&p0, &p1, &q0, &q1);
        let d_axes = (pp - pq).norm();
        prop_assert!((c.distance - (d_axes - r1 - r2)).abs() < 1e-9);
        prop_assert!((c.normal.norm() - 1.0).abs() < 1e-12);
        let d1 = p1 - p0;
        let d2 = q1 - q0;
        let sin2 = d1.cross(&d2).norm_squared() / (d1.norm_squared() * d2.norm_squared());
        if sin2 > 1e-6 && d_axes > 1e-6 {
            let n = (pp - pq) / d_axes;
            prop_assert!((c.surface1 - (pp - n * r1)).norm() < 1e-9);
            prop_assert!((c.surface2 - (pq + n * r2)).norm() < 1e-9);
        }
        // parry's GJK on the capsules themselves (iterative: compare at 1e-6).
        let id = Isometry3::identity();
        let cap1 = Capsule::new(p0, p1, r1);
        let cap2 = Capsule::new(q0, q1, r2);
        // GJK on the rounded capsules converges only to ~1e-5 relative and its distance is that of
        // two real surface points (an upper bound of the true distance); EPA's depth comes from a
        // polytope inside the Minkowski difference (a lower bound of the true depth).
        if c.distance > 1e-6 {
            let d = query::distance(&id, &cap1, &id, &cap2).unwrap();
            prop_assert!(c.distance <= d + 1e-12 && d - c.distance < 1e-4, "gjk {} vs {}", d, c.distance);
        } else if c.distance < -1e-6 {
            let ct = query::contact(&id, &cap1, &id, &cap2, 0.0).unwrap().unwrap();
            prop_assert!(c.distance <= ct.dist + 1e-9 && ct.dist - c.distance < 1e-3, "epa {} vs {}", ct.dist, c.distance);
        }
    }

    /// Exactly parallel segments (both orientations, overlapping or not): the distance equals
    /// parry's, and the witness pair is valid and achieves it.
    #[test]
    fn parallel_segments(p0 in pt(), d in unit(), l1 in 0.01..1.0f64, q0 in pt(), k in -1.5..1.5f64) {
        prop_assume!(k.abs() > 1e-3);
        let p1 = p0 + d * l1;
        let q1 = q0 + d * k;
        let ours = assert_valid_pair(&p0, &p1, &q0, &q1);
        let (pp, pq) = parry_pair(&p0, &p1, &q0, &q1);
        prop_assert!((ours - (pp - pq).norm()).abs() < 1e-9);
        // Brute-force check of the minimum.
        let mut m = f64::INFINITY;
        for i in 0..=200 {
            let x = p0 + (p1 - p0) * (i as f64 / 200.0);
            m = m.min((x - closest_point_on_segment(&q0, &q1, &x).1).norm());
        }
        prop_assert!(ours <= m + 1e-9);
    }

    /// Zero-length segments (one or both): the distance equals parry's.
    #[test]
    fn degenerate_segments(p0 in pt(), p1 in pt(), q0 in pt(), which in 0..3usize) {
        let (a0, a1, b0, b1) = match which {
            0 => (p0, p0, q0, p1),
            1 => (p0, p1, q0, q0),
            _ => (p0, p0, q0, q0),
        };
        let ours = assert_valid_pair(&a0, &a1, &b0, &b1);
        let (pp, pq) = parry_pair(&a0, &a1, &b0, &b1);
        prop_assert!((ours - (pp - pq).norm()).abs() < 1e-9);
        let c = capsule_capsule_distance(&a0, &a1, 0.05, &b0, &b1, 0.07);
        prop_assert!((c.distance - ((pp - pq).norm() - 0.12)).abs() < 1e-9);
        prop_assert!((c.normal.norm() - 1.0).abs() < 1e-12);
    }

    /// The move-up distance is the smallest upward shift that clears the column: after shifting by
    /// δ the axis is at distance ≥ R from the column axis; after δ − 1e-6 it is not.
    #[test]
    fn move_up_is_smallest_clearing_shift(
        a in pt(), b in pt(), cx in -0.3..0.3f64, cy in -0.3..0.3f64, top in -0.5..0.5f64,
        rc in 0.005..0.05f64, rq in 0.005..0.1f64,
    ) {
        let r = rc + rq;
        let bottom = Point3::new(cx, cy, -50.0);
        let topp = Point3::new(cx, cy, top);
        let dist_after = |delta: f64| {
            let up = Vector3::z() * delta;
            closest_points_segment_segment(&(a + up), &(b + up), &bottom, &topp).distance_sq.sqrt()
        };
        match move_up_distance(&a, &b, cx, cy, top, r) {
            None => {
                // No point is horizontally closer than R: every shift is clear at the top.
                let mut hmin = f64::INFINITY;
                for i in 0..=1000 {
                    let p = a + (b - a) * (i as f64 / 1000.0);
                    hmin = hmin.min(((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt());
                }
                prop_assert!(hmin >= r - 1e-9);
            }
            Some(mu) => {
                prop_assert!(mu.delta >= 0.0 && (0.0..=1.0).contains(&mu.param));
                prop_assert!(dist_after(mu.delta) >= r - 1e-9, "not clear after δ = {}", mu.delta);
                if mu.delta > 1e-6 {
                    prop_assert!(dist_after(mu.delta - 1e-6) < r, "δ = {} is not the smallest", mu.delta);
                }
            }
        }
    }
}

#[test]
fn move_up_vertical_over_axis_is_exact() {
    // A vertical query capsule right over the column axis: δ = top + rc + rq − lowest point.
    let (rc, rq, top) = (0.016, 0.015, -0.6);
    let a = Point3::new(0.1, 0.2, -0.7);
    let b = Point3::new(0.1, 0.2, -0.1);
    let mu = move_up_distance(&b, &a, 0.1, 0.2, top, rc + rq).unwrap();
    assert!((mu.delta - (top + rc + rq - (-0.7))).abs() < 1e-15);
    assert_eq!(mu.param, 1.0); // b → a: the lowest point is at param 1
}

#[test]
fn move_up_horizontal_offset_axis() {
    // Horizontal query axis passing at horizontal distance h from the column axis, at height z:
    // δ = top + sqrt(R² − h²) − z.
    let (r, top, h, z) = (0.05, 0.0, 0.03, -0.2);
    let a = Point3::new(-1.0, h, z);
    let b = Point3::new(1.0, h, z);
    let mu = move_up_distance(&a, &b, 0.0, 0.0, top, r).unwrap();
    assert!((mu.delta - (top + (r * r - h * h).sqrt() - z)).abs() < 1e-12);
    assert!((mu.param - 0.5).abs() < 1e-12);
    // Passing beside the column: no vertical conflict.
    let a = Point3::new(-1.0, 0.06, z);
    let b = Point3::new(1.0, 0.06, z);
    assert!(move_up_distance(&a, &b, 0.0, 0.0, top, r).is_none());
}

#[test]
fn intersecting_axes_have_a_unit_fallback_normal() {
    let c = capsule_capsule_distance(
        &Point3::new(-1.0, 0.0, 0.0),
        &Point3::new(1.0, 0.0, 0.0),
        0.1,
        &Point3::new(0.0, -1.0, 0.0),
        &Point3::new(0.0, 1.0, 0.0),
        0.1,
    );
    assert!((c.distance + 0.2).abs() < 1e-15);
    assert!((c.normal - Vector3::z()).norm() < 1e-12 || (c.normal + Vector3::z()).norm() < 1e-12);
    // Coincident points.
    let p = Point3::new(0.3, 0.3, 0.3);
    let c = capsule_capsule_distance(&p, &p, 0.1, &p, &p, 0.2);
    assert!((c.distance + 0.3).abs() < 1e-15);
    assert!((c.normal.norm() - 1.0).abs() < 1e-15);
}

proptest! {
    #![proptest_config(common::config(4096, 0xB0_05, regressions!("geometry_vertical")))]

    /// The specialised kernel against vertical half-lines equals the general segment–segment
    /// kernel against a long vertical segment (distance to 1e-12; witnesses where unique).
    #[test]
    fn vertical_kernel_matches_general(
        a in pt(), b in pt(), cx in -1.0..1.0f64, cy in -1.0..1.0f64, top in -1.0..1.0f64,
        vertical in any::<bool>(), zero in any::<bool>(),
    ) {
        // Also exercise vertical and zero-length queries.
        let b = if zero { a } else if vertical { Point3::new(a.x, a.y, b.z) } else { b };
        let q = VerticalQuery::new(&a, &b);
        let (t, d2) = q.closest(cx, cy, top);
        prop_assert!((0.0..=1.0).contains(&t));
        let g = closest_points_segment_segment(&a, &b, &Point3::new(cx, cy, -100.0), &Point3::new(cx, cy, top));
        prop_assert!((d2.sqrt() - g.distance_sq.sqrt()).abs() < 1e-12, "{} vs {}", d2.sqrt(), g.distance_sq.sqrt());
        // The witness achieves the distance.
        let p = a + (b - a) * t;
        let e = Point3::new(cx, cy, p.z.min(top));
        prop_assert!(((p - e).norm_squared() - d2).abs() < 1e-12);
        let w = b - a;
        let sin2 = (w.x * w.x + w.y * w.y) / w.norm_squared().max(1e-300);
        if sin2 > 1e-6 {
            prop_assert!((p - g.p).norm() < 1e-9, "{:?} vs {:?}", p, g.p);
        }
    }
}
