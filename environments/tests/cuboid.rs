//! The grasped box as a cuboid query ([`QueryShape::Cuboid`]): the closed-form box–column kernel
//! ([`BoxColumnQuery::column`]) against parry and a brute-force move-up oracle, its derivative
//! against finite differences, the culled height-map query against brute force, every-obstacle
//! contacts, the mesh scene, degenerate inputs and buffer reuse.

use crate::common;

use bomp_environments::{
    Bin, BoxColumnQuery, BoxObject, CapsuleHeightMapEnv, CapsuleModelSettings, CollisionEnv,
    ColumnHit, ColumnRadius, Contact, GridSpec, HeightMap, MeshSceneEnv, OrientedBox, QueryShape,
};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, Cuboid, Segment};
use proptest::prelude::*;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// A column capsule: vertical axis through `(cx, cy)` from `zb` up to `zt`, radius `rc`.
#[derive(Clone, Copy, Debug)]
struct Column {
    cx: f64,
    cy: f64,
    zb: f64,
    zt: f64,
    rc: f64,
}

impl Column {
    fn axis(&self) -> Segment {
        Segment::new(
            Point3::new(self.cx, self.cy, self.zb),
            Point3::new(self.cx, self.cy, self.zt),
        )
    }

    fn hit(&self, b: &OrientedBox, max_distance: f64) -> Option<ColumnHit> {
        BoxColumnQuery::new(b).column(self.cx, self.cy, self.zb, self.zt, self.rc, max_distance)
    }
}

/// A uniformly random rotation (rejection sampling of the unit 4-ball).
fn random_rotation(rng: &mut common::Rng) -> UnitQuaternion<f64> {
    loop {
        let q = Quaternion::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        let n = q.norm();
        if n > 0.1 && n <= 1.0 {
            return UnitQuaternion::from_quaternion(q);
        }
    }
}

/// A random rounded box near a random column (half extents 0.01–0.12 m, radius 0–0.01 m,
/// `rc` 0.005–0.02 m, bottom 1 m below the top). Half the cases put the box over the column
/// (mostly move-up), half anywhere around it (mostly plain).
fn random_case(rng: &mut common::Rng) -> (OrientedBox, Column) {
    let zt = rng.uniform(-0.7, -0.2);
    let col = Column {
        cx: rng.uniform(-0.3, 0.8),
        cy: rng.uniform(-0.5, 0.5),
        zb: zt - 1.0,
        zt,
        rc: rng.uniform(0.005, 0.02),
    };
    let rot = random_rotation(rng);
    let h = Vector3::new(
        rng.uniform(0.01, 0.12),
        rng.uniform(0.01, 0.12),
        rng.uniform(0.01, 0.12),
    );
    let radius = if rng.below(4) == 0 {
        0.0
    } else {
        rng.uniform(0.0, 0.01)
    };
    let hw = rot.to_rotation_matrix().into_inner().abs() * h;
    let (ox, oy, oz) = if rng.below(2) == 0 {
        (
            rng.uniform(-0.8, 0.8) * hw.x,
            rng.uniform(-0.8, 0.8) * hw.y,
            rng.uniform(-hw.z - 0.02, hw.z + 0.03),
        )
    } else {
        let (rx, ry) = (hw.x + col.rc + 0.05, hw.y + col.rc + 0.05);
        (
            rng.uniform(-rx, rx),
            rng.uniform(-ry, ry),
            rng.uniform(-hw.z - 0.1, hw.z + 0.1),
        )
    };
    let pose = Isometry3::from_parts(Translation3::new(col.cx + ox, col.cy + oy, zt + oz), rot);
    (OrientedBox::new(pose, h, radius).unwrap(), col)
}

/// parry's distance between the core box (pose moved by `lift` up) and the column axis.
fn parry_core_axis_distance(b: &OrientedBox, col: &Column, lift: f64) -> f64 {
    let pose = Translation3::new(0.0, 0.0, lift) * b.pose;
    query::distance(
        &pose,
        &Cuboid::new(b.half_extents),
        &Isometry3::identity(),
        &col.axis(),
    )
    .unwrap()
}

/// Brute-force move-up oracle: the smallest upward shift `s ∈ [0, 2]` after which the core box
/// is at least `R = rc + radius` from the column axis (bisection, 60 iterations).
fn lift_oracle(b: &OrientedBox, col: &Column) -> f64 {
    let big_r = col.rc + b.radius;
    let clear = |s: f64| parry_core_axis_distance(b, col, s) >= big_r;
    if clear(0.0) {
        return 0.0;
    }
    assert!(
        clear(2.0),
        "a 2 m lift must clear the column: {b:?} {col:?}"
    );
    let (mut lo, mut hi) = (0.0, 2.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if clear(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// How far `p` is from the surface of the core box (0 on the surface; positive outside, negative
/// inside).
fn surface_offset(b: &OrientedBox, p: &Point3<f64>) -> f64 {
    let l = b.pose.inverse_transform_point(p);
    let outside = Vector3::new(
        (l.x.abs() - b.half_extents.x).max(0.0),
        (l.y.abs() - b.half_extents.y).max(0.0),
        (l.z.abs() - b.half_extents.z).max(0.0),
    );
    if outside.norm() > 0.0 {
        outside.norm()
    } else {
        (l.x.abs() - b.half_extents.x)
            .max(l.y.abs() - b.half_extents.y)
            .max(l.z.abs() - b.half_extents.z)
    }
}

fn as_contact(h: &ColumnHit) -> Contact {
    h.contact(0)
}

/// `b` moved rigidly by a step `s` of twist component `k`: translation along world x, y, z for
/// `k = 0, 1, 2`, rotation about the world x, y, z axes through the world origin for `k = 3, 4, 5`.
fn moved(b: &OrientedBox, k: usize, s: f64) -> OrientedBox {
    let mut v = Vector3::zeros();
    v[k % 3] = s;
    let m = if k < 3 {
        Isometry3::translation(v.x, v.y, v.z)
    } else {
        Isometry3::rotation(v)
    };
    OrientedBox {
        pose: m * b.pose,
        ..*b
    }
}

/// Exact distance between two disjoint cuboids: the minimum over vertex–box (both ways) and
/// edge–edge pairs (the closest features of two disjoint convex polyhedra are among these).
fn cuboid_cuboid_distance_exact(
    p1: &Isometry3<f64>,
    h1: &Vector3<f64>,
    p2: &Isometry3<f64>,
    h2: &Vector3<f64>,
) -> f64 {
    fn corners(p: &Isometry3<f64>, h: &Vector3<f64>) -> [Point3<f64>; 8] {
        std::array::from_fn(|i| {
            let s = |k: usize| if i & (1 << k) != 0 { 1.0 } else { -1.0 };
            p * Point3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)
        })
    }
    fn point_box(p: &Isometry3<f64>, h: &Vector3<f64>, q: &Point3<f64>) -> f64 {
        let l = p.inverse_transform_point(q);
        Vector3::new(
            (l.x.abs() - h.x).max(0.0),
            (l.y.abs() - h.y).max(0.0),
            (l.z.abs() - h.z).max(0.0),
        )
        .norm()
    }
    fn edges(c: &[Point3<f64>; 8]) -> Vec<Segment> {
        let mut out = Vec::new();
        for i in 0..8 {
            for k in 0..3 {
                if i & (1 << k) == 0 {
                    out.push(Segment::new(c[i], c[i | (1 << k)]));
                }
            }
        }
        out
    }
    let (c1, c2) = (corners(p1, h1), corners(p2, h2));
    let mut d = f64::INFINITY;
    for q in &c1 {
        d = d.min(point_box(p2, h2, q));
    }
    for q in &c2 {
        d = d.min(point_box(p1, h1, q));
    }
    let id = Isometry3::identity();
    for e1 in edges(&c1) {
        for e2 in edges(&c2) {
            d = d.min(query::distance(&id, &e1, &id, &e2).unwrap());
        }
    }
    d
}

/// Penetration depth of two overlapping convex point sets `A`, `B` (the length of the smallest
/// translation of `B` that separates them): the distance from the origin to the boundary of the
/// Minkowski difference `A − B`, from its convex hull (parry's `convex_hull`), as the minimum
/// over its facets of the origin's distance to the facet plane.
fn penetration_depth_hull(a: &[Point3<f64>], b: &[Point3<f64>]) -> f64 {
    let diff: Vec<Point3<f64>> = a
        .iter()
        .flat_map(|p| b.iter().map(move |q| Point3::from(p - q)))
        .collect();
    let (verts, tris) = parry3d_f64::transformation::convex_hull(&diff);
    let mut depth = f64::INFINITY;
    for t in &tris {
        let [p0, p1, p2] = t.map(|i| verts[i as usize]);
        let n = (p1 - p0).cross(&(p2 - p0));
        let len = n.norm();
        if len < 1e-12 {
            continue; // a sliver; its plane is also that of a neighbouring facet
        }
        depth = depth.min((n / len).dot(&p0.coords).abs());
    }
    depth
}

// ---------------------------------------------------------------------------------------------
// 1. Plain distance vs parry
// ---------------------------------------------------------------------------------------------

/// Outside the move-up regime the kernel's distance plus `R` is parry's exact distance between the
/// core box and the column axis; `point` is on the box surface, `env_point` on the axis, and the
/// witnesses are `distance + R` apart along the gradient.
#[test]
fn plain_distance_matches_parry() {
    let mut rng = common::Rng(0xC0B0_0001);
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for case in 0..4000 {
        let (b, col) = random_case(&mut rng);
        let hit = col.hit(&b, f64::INFINITY).expect("no max distance");
        if hit.move_up {
            continue;
        }
        compared += 1;
        let big_r = col.rc + b.radius;
        let exact = parry_core_axis_distance(&b, &col, 0.0);
        worst = worst.max((hit.distance + big_r - exact).abs());
        assert!(
            (hit.distance + big_r - exact).abs() < 1e-7,
            "case {case}: kernel {} + R {big_r} vs parry {exact}\n{b:?}\n{col:?}",
            hit.distance
        );
        assert!(exact > col.rc - 1e-7, "case {case}: plain regime inside rc");
        assert!(
            surface_offset(&b, &hit.point).abs() < 1e-9,
            "case {case}: point {:?} is {} off the box surface",
            hit.point,
            surface_offset(&b, &hit.point)
        );
        let e = hit.env_point;
        assert!(
            (e.x - col.cx).abs() < 1e-12
                && (e.y - col.cy).abs() < 1e-12
                && e.z >= col.zb - 1e-12
                && e.z <= col.zt + 1e-12,
            "case {case}: env_point {e:?} not on the axis {col:?}"
        );
        let diff = hit.point - hit.env_point;
        assert!((diff.norm() - (hit.distance + big_r)).abs() < 1e-9);
        assert!((hit.gradient.norm() - 1.0).abs() < 1e-12);
        assert!((diff - hit.gradient * diff.norm()).norm() < 1e-9);
        // Outside move-up the plain fields repeat the contact.
        assert!(!hit.core_overlap);
        assert_eq!(
            (hit.plain, hit.plain_gradient, hit.plain_point),
            (hit.distance, hit.gradient, hit.point)
        );
        // max_distance filters on the plain distance.
        assert!(col.hit(&b, hit.distance + 1e-9).is_some());
        assert!(col.hit(&b, hit.distance).is_none());
    }
    println!(
        "plain_distance_matches_parry: {compared} plain cases compared, worst error {worst:e}"
    );
    assert!(compared >= 1000, "only {compared} plain cases");
}

// ---------------------------------------------------------------------------------------------
// 2. Move-up value vs a brute-force oracle
// ---------------------------------------------------------------------------------------------

/// In the move-up regime the distance is `−δ`, `δ` the smallest upward shift after which the core
/// box is `R` from the axis (bisection on parry's distance), and `−δ` never exceeds the plain
/// signed distance (a shift of length `δ` clears the column; distance is 1-Lipschitz).
#[test]
fn move_up_matches_bisection_oracle() {
    let mut rng = common::Rng(0xC0B0_0002);
    let mut compared = 0;
    let mut lifted = 0;
    let mut overlapping = 0;
    let mut worst: f64 = 0.0;
    for case in 0..4000 {
        let (b, col) = random_case(&mut rng);
        let hit = col.hit(&b, f64::INFINITY).expect("no max distance");
        if !hit.move_up {
            continue;
        }
        compared += 1;
        let delta = -hit.distance;
        assert!(delta >= 0.0, "case {case}: negative lift {delta}");
        if delta > 0.0 {
            lifted += 1;
        }
        let oracle = lift_oracle(&b, &col);
        worst = worst.max((delta - oracle).abs());
        assert!(
            (delta - oracle).abs() < 1e-6,
            "case {case}: lift {delta} vs oracle {oracle}\n{b:?}\n{col:?}"
        );
        let big_r = col.rc + b.radius;
        let core = parry_core_axis_distance(&b, &col, 0.0);
        assert!(
            core <= col.rc + 1e-7,
            "case {case}: move-up with core distance {core} > rc"
        );
        let plain = if core > 0.0 {
            core - big_r
        } else {
            // The axis passes through the core box: minus the penetration depth. (parry's EPA
            // for a cuboid against a segment is no oracle: it under-reports the depth by up to
            // 5 cm here; the Minkowski-difference hull is exact.)
            overlapping += 1;
            let axis = col.axis();
            -penetration_depth_hull(&b.corners(), &[axis.a, axis.b]) - big_r
        };
        assert!(
            -delta <= plain + 1e-9,
            "case {case}: -delta {} above the plain distance {plain}",
            -delta
        );
        // The contact's own plain distance (`Contact::plain`): the signed distance without the
        // move-up rule, a penetration depth when the axis passes through the core box.
        if core > 1e-7 {
            assert!(
                !hit.core_overlap,
                "case {case}: core overlap at distance {core}"
            );
        }
        if hit.core_overlap {
            assert!(core < 1e-7, "case {case}");
            assert!(hit.plain <= -big_r);
        } else {
            assert!(
                surface_offset(&b, &hit.plain_point).abs() < 1e-9,
                "case {case}"
            );
            assert!((hit.plain_gradient.norm() - 1.0).abs() < 1e-12);
        }
        assert!(
            (hit.plain - plain).abs() < 1e-6,
            "case {case}: plain {} vs parry {plain} (core overlap {})",
            hit.plain,
            hit.core_overlap
        );
        // The witnesses of the cleared position: env_point is the top of the axis, point on the
        // box surface, the gradient lifts at rate 1.
        assert_eq!(hit.env_point, Point3::new(col.cx, col.cy, col.zt));
        assert!(surface_offset(&b, &hit.point).abs() < 1e-9);
        assert_eq!(hit.gradient.z, 1.0);
        let shifted = hit.point + Vector3::z() * delta;
        let gap = (shifted - hit.env_point).norm();
        // After the lift the material point touches the rounded top of the axis.
        assert!(
            (gap - big_r).abs() < 1e-7,
            "case {case}: lifted witness {gap} from the axis top, R {big_r}"
        );
    }
    println!(
        "move_up_matches_bisection_oracle: {compared} move-up cases compared ({lifted} with δ > 0, \
         {overlapping} with the axis through the core box), worst lift error {worst:e}"
    );
    assert!(
        compared >= 1000 && overlapping >= 100,
        "{compared} move-up, {overlapping} overlapping"
    );
}

// ---------------------------------------------------------------------------------------------
// 3. Derivative vs central finite differences
// ---------------------------------------------------------------------------------------------

/// Central difference of `f` (value, regime) at 0 with step `h`, or `None` at a kink: when the
/// regime differs anywhere in ±h, when the one-sided differences at +h and −h disagree by more
/// than 0.05, or when the central differences with steps h and h/2 disagree by more than `tol / 2`.
fn central_difference(f: impl Fn(f64) -> (f64, bool), h: f64, tol: f64) -> Option<f64> {
    let samples = [f(-h), f(-0.5 * h), f(0.0), f(0.5 * h), f(h)];
    if samples.iter().any(|s| s.1 != samples[2].1) {
        return None;
    }
    let [m1, m05, z, p05, p1] = samples.map(|s| s.0);
    let (fwd, bwd) = ((p1 - z) / h, (z - m1) / h);
    let central = (p1 - m1) / (2.0 * h);
    let central_half = (p05 - m05) / h;
    ((fwd - bwd).abs() <= 0.05 && (central - central_half).abs() <= 0.5 * tol).then_some(central)
}

/// `twist_gradient` is the derivative of the distance w.r.t. translations and rotations about the
/// world origin, compared with central differences (h = 1e-6) in both regimes; likewise the
/// twist `(plain_gradient, plain_point × plain_gradient)` of `plain` for move-up contacts whose
/// core does not meet the axis.
///
/// Skipped, and counted: grazing move-up contacts (`|gradient_xy| > 3`: the tilt is capped at
/// `n_z ≥ MIN_MOVE_UP_NORMAL_Z` and the lift is ill-conditioned there); components where the
/// regime changes within ±h (the distance jumps at the regime boundary); and kinks (see
/// [`central_difference`]). At least half of all cases, and at least 30 of each regime, must be
/// compared on all six components.
#[test]
fn twist_gradient_matches_finite_differences() {
    let mut rng = common::Rng(0xC0B0_0003);
    let h = 1e-6;
    let n_cases = 3000;
    let (mut cmp_up, mut cmp_plain, mut cmp_plain_field) = (0, 0, 0);
    let (mut grazing, mut kink_components) = (0, 0);
    for case in 0..n_cases {
        let (b, col) = random_case(&mut rng);
        let hit = col.hit(&b, f64::INFINITY).unwrap();
        let (gt, gr) = as_contact(&hit).twist_gradient();
        let regime = |s: &ColumnHit| (s.move_up, s.core_overlap) == (hit.move_up, hit.core_overlap);
        // The plain distance's own derivative, where it is a distance (the core clears the axis).
        if hit.move_up && !hit.core_overlap {
            let pg = hit.plain_gradient;
            let pr = hit.plain_point.coords.cross(&pg);
            let mut all = true;
            for k in 0..6 {
                let analytic = if k < 3 { pg[k] } else { pr[k - 3] };
                let tol = 1e-6 + 1e-4 * analytic.abs();
                let f = |s: f64| {
                    let x = col.hit(&moved(&b, k, s), f64::INFINITY).unwrap();
                    (x.plain, regime(&x))
                };
                match central_difference(f, h, tol) {
                    Some(fd) => assert!(
                        (fd - analytic).abs() <= tol,
                        "case {case} plain component {k}: fd {fd} vs analytic {analytic}\n\
                         {b:?}\n{col:?}\n{hit:?}"
                    ),
                    None => all = false,
                }
            }
            if all {
                cmp_plain_field += 1;
            }
        }
        if hit.move_up && hit.gradient.xy().norm() > 3.0 {
            grazing += 1;
            continue;
        }
        let mut all = true;
        for k in 0..6 {
            let analytic = if k < 3 { gt[k] } else { gr[k - 3] };
            let tol = 1e-6 + 1e-4 * analytic.abs();
            let f = |s: f64| {
                let x = col.hit(&moved(&b, k, s), f64::INFINITY).unwrap();
                (x.distance, x.move_up == hit.move_up)
            };
            match central_difference(f, h, tol) {
                Some(fd) => assert!(
                    (fd - analytic).abs() <= tol,
                    "case {case} component {k} (move_up {}): fd {fd} vs analytic {analytic}\n\
                     {b:?}\n{col:?}\n{hit:?}",
                    hit.move_up
                ),
                None => {
                    all = false;
                    kink_components += 1;
                }
            }
        }
        if all {
            if hit.move_up {
                cmp_up += 1;
            } else {
                cmp_plain += 1;
            }
        }
    }
    println!(
        "twist_gradient_matches_finite_differences: {n_cases} cases, {cmp_up} move-up and \
         {cmp_plain} plain compared on all 6 components, {grazing} grazing skipped, \
         {kink_components} components skipped at kinks; `plain` of {cmp_plain_field} move-up \
         contacts compared"
    );
    assert!(cmp_up + cmp_plain >= n_cases / 2, "too many skipped");
    assert!(
        cmp_up >= 30 && cmp_plain >= 30,
        "{cmp_up} move-up, {cmp_plain} plain"
    );
    assert!(cmp_plain_field >= 30, "{cmp_plain_field} plain fields");
}

/// The derivative through the environment: contacts of a height map (several columns each) agree
/// with finite differences of the same obstacle's distance.
#[test]
fn env_contact_gradients_match_finite_differences() {
    let bin = Bin::default();
    let spec = GridSpec::for_bin(&bin, 30, 40).unwrap();
    let mut rng = common::Rng(0xC0B0_0013);
    let boxes = random_pile(&mut rng, &bin, 8);
    let map = HeightMap::from_boxes(&boxes, &spec).unwrap();
    let env = CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
    let h = 1e-6;
    let (mut compared, mut total) = (0, 0);
    let mut out = Vec::new();
    for _ in 0..200 {
        let b = random_query_box(&mut rng, &bin);
        env.contacts(&QueryShape::Cuboid(b), 0.05, &mut out);
        let base = out.clone();
        for c in &base {
            total += 1;
            if c.move_up && c.gradient.xy().norm() > 3.0 {
                continue;
            }
            let (gt, gr) = c.twist_gradient();
            let mut ok = true;
            for k in 0..6 {
                let analytic = if k < 3 { gt[k] } else { gr[k - 3] };
                let tol = 1e-6 + 1e-4 * analytic.abs();
                let f = |s: f64| {
                    let mut tmp = Vec::new();
                    env.contacts(&QueryShape::Cuboid(moved(&b, k, s)), 0.06, &mut tmp);
                    match tmp.iter().find(|o| o.obstacle == c.obstacle) {
                        Some(o) => (o.distance, o.move_up == c.move_up),
                        None => (f64::NAN, false),
                    }
                };
                match central_difference(f, h, tol) {
                    Some(fd) => assert!(
                        (fd - analytic).abs() <= tol,
                        "component {k}: fd {fd} vs {analytic}\n{b:?}\n{c:?}"
                    ),
                    None => ok = false,
                }
            }
            if ok {
                compared += 1;
            }
        }
    }
    println!(
        "env_contact_gradients_match_finite_differences: {compared} of {total} contacts compared"
    );
    assert!(
        total >= 200 && compared * 2 >= total,
        "{compared} of {total}"
    );
}

// ---------------------------------------------------------------------------------------------
// 4. Culled == brute force on random height maps
// ---------------------------------------------------------------------------------------------

/// Random boxes resting at random heights in the bin (any orientation).
fn random_pile(rng: &mut common::Rng, bin: &Bin, n: usize) -> Vec<BoxObject> {
    let [x0, y0] = bin.inner_min_xy();
    let [x1, y1] = bin.inner_max_xy();
    (0..n)
        .map(|_| {
            let q = random_rotation(rng);
            BoxObject {
                size: [
                    rng.uniform(0.05, 0.25),
                    rng.uniform(0.05, 0.25),
                    rng.uniform(0.03, 0.15),
                ],
                position: [
                    rng.uniform(x0, x1),
                    rng.uniform(y0, y1),
                    bin.floor_z() + rng.uniform(0.0, 0.3),
                ],
                quaternion_xyzw: [q.i, q.j, q.k, q.w],
            }
        })
        .collect()
}

/// A random grasped-box query over (and a little beyond) the bin, near the pile's heights.
fn random_query_box(rng: &mut common::Rng, bin: &Bin) -> OrientedBox {
    let [x0, y0] = bin.inner_min_xy();
    let [x1, y1] = bin.inner_max_xy();
    let pose = Isometry3::from_parts(
        Translation3::new(
            rng.uniform(x0 - 0.1, x1 + 0.1),
            rng.uniform(y0 - 0.1, y1 + 0.1),
            rng.uniform(bin.floor_z(), bin.rim_z() + 0.1),
        ),
        random_rotation(rng),
    );
    let h = Vector3::new(
        rng.uniform(0.01, 0.15),
        rng.uniform(0.01, 0.15),
        rng.uniform(0.01, 0.15),
    );
    OrientedBox::new(pose, h, rng.uniform(0.0, 0.01)).unwrap()
}

fn random_query_capsule(rng: &mut common::Rng, bin: &Bin) -> Capsule {
    let [x0, y0] = bin.inner_min_xy();
    let [x1, y1] = bin.inner_max_xy();
    let a = Point3::new(
        rng.uniform(x0 - 0.1, x1 + 0.1),
        rng.uniform(y0 - 0.1, y1 + 0.1),
        rng.uniform(bin.floor_z(), bin.rim_z() + 0.1),
    );
    let d = random_rotation(rng) * Vector3::x();
    Capsule::new(a, a + d * rng.uniform(0.0, 0.4), rng.uniform(0.005, 0.05))
}

proptest! {
    #![proptest_config(common::config(256, 0xC0B0_0004, regressions!("cuboid")))]

    /// `contacts` (culled) returns the same obstacles in the same order as brute force over every
    /// cell, for cuboid queries (identical contacts: the same kernel) and capsule queries
    /// (distances to 1e-9: the brute force uses the general segment kernel); and the cuboid
    /// contacts are exactly the columns whose parry distance minus `R` is below `max_distance`.
    #[test]
    fn culled_equals_brute_force(
        seed in any::<u64>(), rows in 4usize..36, cols in 4usize..46, n_boxes in 0usize..14,
        inscribed in any::<bool>(), carve in any::<bool>(),
        max_d in prop_oneof![0.0..0.1f64, Just(f64::INFINITY), -0.01..0.0f64],
    ) {
        let mut rng = common::Rng(seed);
        let bin = Bin::default();
        let spec = GridSpec::for_bin(&bin, rows, cols).unwrap();
        let boxes = random_pile(&mut rng, &bin, n_boxes);
        let map = HeightMap::from_boxes(&boxes, &spec).unwrap();
        let settings = CapsuleModelSettings {
            column_radius: if inscribed { ColumnRadius::Inscribed } else { ColumnRadius::BoundingCircle },
            ..Default::default()
        };
        let mut env = CapsuleHeightMapEnv::for_bin(map, &bin, &settings).unwrap();
        if carve {
            let c = random_query_capsule(&mut rng, &bin);
            env.carve(&[c], 0.0);
        }
        let rc = env.column_radius();
        let (mut fast, mut slow) = (Vec::new(), Vec::new());
        for _ in 0..3 {
            let b = random_query_box(&mut rng, &bin);
            let shape = QueryShape::Cuboid(b);
            env.contacts(&shape, max_d, &mut fast);
            env.contacts_brute_force(&shape, max_d, &mut slow);
            prop_assert_eq!(&fast, &slow);
            prop_assert!(fast.windows(2).all(|w| w[0].obstacle < w[1].obstacle));
            // Independent oracle over every column capsule.
            let big_r = rc + b.radius;
            let mut k = 0;
            for r in 0..env.rows() {
                for c in 0..env.cols() {
                    let Some(cap) = env.column_capsule(r, c) else { continue };
                    let index = r * env.cols() + c;
                    let d = query::distance(
                        &b.pose, &Cuboid::new(b.half_extents), &Isometry3::identity(), &cap.segment,
                    ).unwrap();
                    let plain = d - big_r;
                    let found = fast.iter().find(|x| x.obstacle == index);
                    if (plain - max_d).abs() < 1e-7 {
                        k += usize::from(found.is_some());
                        continue; // at the threshold: either answer is right to rounding
                    }
                    if plain < max_d {
                        let x = found.ok_or_else(|| TestCaseError::fail(format!(
                            "column {index} at plain distance {plain} < {max_d} missing")))?;
                        k += 1;
                        if (d - rc).abs() > 1e-7 {
                            prop_assert_eq!(x.move_up, d <= rc);
                        }
                        if !x.move_up {
                            prop_assert!((x.distance - plain).abs() < 1e-7, "{} vs {}", x.distance, plain);
                        }
                    } else {
                        prop_assert!(found.is_none(), "column {} at {} >= {} reported", index, plain, max_d);
                    }
                }
            }
            // every reported column is one the oracle accounts for (the rest are walls)
            let columns = fast.iter().filter(|x| x.obstacle < env.rows() * env.cols()).count();
            prop_assert_eq!(k, columns);
        }
        for _ in 0..3 {
            let cap = random_query_capsule(&mut rng, &bin);
            let shape = QueryShape::Capsule(cap);
            env.contacts(&shape, max_d, &mut fast);
            env.contacts_brute_force(&shape, max_d, &mut slow);
            prop_assert_eq!(fast.len(), slow.len(), "{:?}\nvs\n{:?}", fast, slow);
            for (f, s) in fast.iter().zip(&slow) {
                prop_assert_eq!(f.obstacle, s.obstacle);
                prop_assert_eq!(f.move_up, s.move_up);
                prop_assert!((f.distance - s.distance).abs() < 1e-9, "{:?} vs {:?}", f, s);
            }
        }
    }
}

/// The same comparison on fixed, busier maps, counting how many contacts were compared (so the
/// property cannot pass vacuously).
#[test]
fn culled_equals_brute_force_with_coverage() {
    let bin = Bin::default();
    let mut rng = common::Rng(0xC0B0_0014);
    let (mut boxes_cmp, mut caps_cmp, mut move_ups) = (0, 0, 0);
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let spec = GridSpec::for_bin(&bin, 30, 40).unwrap();
        let pile = random_pile(&mut rng, &bin, 12);
        let map = HeightMap::from_boxes(&pile, &spec).unwrap();
        let env =
            CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
        for _ in 0..20 {
            let b = random_query_box(&mut rng, &bin);
            let shape = QueryShape::Cuboid(b);
            env.contacts(&shape, 0.05, &mut fast);
            env.contacts_brute_force(&shape, 0.05, &mut slow);
            assert_eq!(fast, slow);
            boxes_cmp += fast.len();
            move_ups += fast.iter().filter(|c| c.move_up).count();
            let cap = random_query_capsule(&mut rng, &bin);
            let shape = QueryShape::Capsule(cap);
            env.contacts(&shape, 0.05, &mut fast);
            env.contacts_brute_force(&shape, 0.05, &mut slow);
            assert_eq!(fast.len(), slow.len());
            for (f, s) in fast.iter().zip(&slow) {
                assert_eq!((f.obstacle, f.move_up), (s.obstacle, s.move_up));
                assert!((f.distance - s.distance).abs() < 1e-9, "{f:?} vs {s:?}");
            }
            caps_cmp += fast.len();
        }
    }
    println!(
        "culled_equals_brute_force_with_coverage: {boxes_cmp} cuboid contacts ({move_ups} move-up), \
         {caps_cmp} capsule contacts compared"
    );
    assert!(boxes_cmp >= 1000 && move_ups >= 100 && caps_cmp >= 1000);
}

/// Removed (carved) columns are never contacts, also with an infinite `max_distance` (where
/// `top + reach` is `−∞ + ∞ = NaN` and must not let a removed column through to the kernel).
#[test]
fn removed_columns_are_never_contacts() {
    let spec = GridSpec {
        origin: [0.0, 0.0],
        cell_size: [0.02, 0.02],
        rows: 8,
        cols: 8,
        floor_z: -0.75,
    };
    let mut map = HeightMap::flat(spec).unwrap();
    map.set_height(3, 3, -0.6).unwrap();
    let mut env = CapsuleHeightMapEnv::new(map, &CapsuleModelSettings::default()).unwrap();
    let [cx, cy] = env.height_map().cell_center(3, 3);
    let carved = env.carve(
        &[Capsule::new(
            Point3::new(cx, cy, -0.62),
            Point3::new(cx, cy, -0.55),
            0.005,
        )],
        0.0,
    );
    assert!(carved.contains(&(3, 3)), "{carved:?}");
    let removed: Vec<usize> = carved.iter().map(|&(r, c)| r * env.cols() + c).collect();
    let b = OrientedBox::new(
        Isometry3::translation(cx, cy, -0.6),
        Vector3::new(0.03, 0.02, 0.01),
        0.0,
    )
    .unwrap();
    let cap = Capsule::new(
        Point3::new(cx - 0.02, cy, -0.6),
        Point3::new(cx + 0.02, cy, -0.58),
        0.01,
    );
    for shape in [QueryShape::Cuboid(b), QueryShape::Capsule(cap)] {
        for max_d in [f64::INFINITY, 1.0] {
            let (mut fast, mut slow) = (Vec::new(), Vec::new());
            env.contacts(&shape, max_d, &mut fast);
            env.contacts_brute_force(&shape, max_d, &mut slow);
            assert_eq!(fast.len(), 64 - removed.len(), "{shape:?} {max_d}");
            assert_eq!(fast.len(), slow.len());
            for (f, s) in fast.iter().zip(&slow) {
                assert!(
                    !removed.contains(&f.obstacle),
                    "removed column {} reported",
                    f.obstacle
                );
                assert!(f.distance.is_finite());
                assert_eq!(f.obstacle, s.obstacle);
                assert!((f.distance - s.distance).abs() < 1e-9);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Every obstacle within max_distance
// ---------------------------------------------------------------------------------------------

/// A box wedged between two tall walls of columns gets contacts on both sides, pushing it in
/// opposite y directions.
#[test]
fn wedged_box_is_pushed_by_both_neighbours() {
    let spec = GridSpec {
        origin: [0.0, 0.0],
        cell_size: [0.01, 0.01],
        rows: 20,
        cols: 20,
        floor_z: 0.0,
    };
    let mut map = HeightMap::flat(spec).unwrap();
    for r in 0..20 {
        map.set_height(r, 5, 0.1).unwrap(); // axis at y = 0.055
        map.set_height(r, 14, 0.1).unwrap(); // axis at y = 0.145
    }
    let env = CapsuleHeightMapEnv::new(map, &CapsuleModelSettings::default()).unwrap();
    let rc = env.column_radius();
    for yaw in [0.0, 0.03, -0.03] {
        // Faces at y = 0.1 ± 0.035, 1 cm from each wall's axes; z from 0.02 to 0.08.
        let pose = Isometry3::from_parts(
            Translation3::new(0.1, 0.1, 0.05),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        let b = OrientedBox::new(pose, Vector3::new(0.04, 0.035, 0.03), 0.001).unwrap();
        let mut out = Vec::new();
        env.contacts(&QueryShape::Cuboid(b), 0.02, &mut out);
        let mut brute = Vec::new();
        env.contacts_brute_force(&QueryShape::Cuboid(b), 0.02, &mut brute);
        assert_eq!(out, brute);
        assert!(out.windows(2).all(|w| w[0].obstacle < w[1].obstacle));
        // Wall columns beside the box (rows 7..=12, centres x = 0.075..0.125, inside the box's
        // x extent 0.06..0.14) push straight sideways; every wall contact pushes away from its wall.
        let beside = |c: &Contact| (7..=12).contains(&(c.obstacle / 20));
        let left: Vec<&Contact> = out.iter().filter(|c| c.obstacle % 20 == 5).collect();
        let right: Vec<&Contact> = out.iter().filter(|c| c.obstacle % 20 == 14).collect();
        assert_eq!(
            left.iter().filter(|c| beside(c)).count(),
            6,
            "yaw {yaw}: {left:?}"
        );
        assert_eq!(
            right.iter().filter(|c| beside(c)).count(),
            6,
            "yaw {yaw}: {right:?}"
        );
        for c in &left {
            assert!(!c.move_up && c.gradient.y > 0.0, "yaw {yaw}: {c:?}");
        }
        for c in &right {
            assert!(!c.move_up && c.gradient.y < 0.0, "yaw {yaw}: {c:?}");
        }
        for c in left.iter().chain(&right).filter(|c| beside(c)) {
            assert!(c.gradient.y.abs() > 0.99, "yaw {yaw}: {c:?}");
        }
        let closest = |v: &[&Contact]| v.iter().map(|c| c.distance).fold(f64::INFINITY, f64::min);
        if yaw == 0.0 {
            let expected = 0.01 - rc - 0.001;
            assert!(
                (closest(&left) - expected).abs() < 1e-12,
                "{}",
                closest(&left)
            );
            assert!(
                (closest(&right) - expected).abs() < 1e-12,
                "{}",
                closest(&right)
            );
            // The floor columns under the box (tops at 0, box bottom at 0.02) are contacts too.
            assert!(out.iter().any(|c| c.gradient.z > 0.99));
        }
        // Every returned contact is within max_distance, and the closest contact is one of them.
        assert!(out.iter().all(|c| c.distance < 0.02));
        let mut scratch = Vec::new();
        let best = env
            .closest_contact(&QueryShape::Cuboid(b), 0.02, &mut scratch)
            .unwrap();
        assert!(out.contains(&best));
    }
}

// ---------------------------------------------------------------------------------------------
// 6. Mesh scenes
// ---------------------------------------------------------------------------------------------

fn mesh_pile() -> (Bin, Vec<BoxObject>) {
    let bin = Bin::default();
    let z = bin.floor_z();
    let q = UnitQuaternion::from_euler_angles(0.2, 0.1, 0.8);
    (
        bin,
        vec![
            BoxObject::axis_aligned([0.2286, 0.1524, 0.0762], [0.40, -0.30, z + 0.0381]),
            BoxObject::axis_aligned([0.1778, 0.127, 0.0508], [0.62, 0.10, z + 0.0254]),
            BoxObject {
                size: [0.1524, 0.1016, 0.0762],
                position: [0.55, 0.35, z + 0.08],
                quaternion_xyzw: [q.i, q.j, q.k, q.w],
            },
        ],
    )
}

/// Cuboid contacts of a mesh scene: the BVH query equals brute force, and separated distances are
/// the exact cuboid–cuboid distance minus the radius (checked against parry's `query::distance`
/// and an exact vertex/edge oracle); every object closer than `max_distance` is reported.
#[test]
fn mesh_scene_cuboid_contacts() {
    let (bin, boxes) = mesh_pile();
    let env = MeshSceneEnv::from_boxes(&boxes, Some(&bin)).unwrap();
    let mut rng = common::Rng(0xC0B0_0006);
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    let (mut separated, mut penetrating, mut total) = (0, 0, 0);
    let mut parry_worst: f64 = 0.0;
    let mut pen_worst: f64 = 0.0;
    let mut pen_off = 0;
    for case in 0..600 {
        let b = random_query_box(&mut rng, &bin);
        let max_d = match case % 3 {
            0 => f64::INFINITY,
            1 => rng.uniform(0.0, 0.1),
            _ => rng.uniform(-0.01, 0.0),
        };
        let shape = QueryShape::Cuboid(b);
        env.contacts(&shape, max_d, &mut fast);
        env.contacts_brute_force(&shape, max_d, &mut slow);
        assert_eq!(fast, slow, "case {case}");
        total += fast.len();
        for (i, o) in env.objects().iter().enumerate() {
            let h2 = o.shape.as_cuboid().expect("box scene").half_extents;
            let pd = query::distance(
                &b.pose,
                &Cuboid::new(b.half_extents),
                &o.pose,
                o.shape.as_ref(),
            )
            .unwrap();
            let found = fast.iter().find(|c| c.obstacle == i);
            if pd > 1e-6 {
                let exact = cuboid_cuboid_distance_exact(&b.pose, &b.half_extents, &o.pose, &h2);
                parry_worst = parry_worst.max((pd - exact).abs());
                let plain = exact - b.radius;
                if (plain - max_d).abs() < 1e-7 {
                    continue;
                }
                match found {
                    Some(c) => {
                        assert!(
                            plain < max_d,
                            "case {case}: object {i} at {plain} >= {max_d}"
                        );
                        assert!(
                            (c.distance - plain).abs() < 1e-7,
                            "case {case}: object {i}: contact {} vs exact {plain} (parry {})",
                            c.distance,
                            pd - b.radius
                        );
                        assert!(
                            (c.distance - (pd - b.radius)).abs() < 1e-7,
                            "case {case}: object {i}: contact {} vs parry {}",
                            c.distance,
                            pd - b.radius
                        );
                        assert_eq!(
                            (c.plain, c.move_up, c.core_overlap),
                            (c.distance, false, false)
                        );
                        assert!((c.gradient.norm() - 1.0).abs() < 1e-9);
                        assert!(surface_offset(&b, &c.point).abs() < 1e-7);
                        separated += 1;
                    }
                    None => assert!(
                        !(plain < max_d),
                        "case {case}: object {i} at {plain} missing"
                    ),
                }
            } else if pd == 0.0 && max_d >= 0.0 {
                // Overlapping cores: a penetration contact, at most −radius.
                let c =
                    found.unwrap_or_else(|| panic!("case {case}: overlapping object {i} missing"));
                assert!(c.distance <= -b.radius + 1e-9, "case {case}: {c:?}");
                let other: Vec<Point3<f64>> = {
                    let cub =
                        BoxObject::axis_aligned([2.0 * h2.x, 2.0 * h2.y, 2.0 * h2.z], [0.0; 3]);
                    cub.corners().iter().map(|p| o.pose * p).collect()
                };
                let depth = penetration_depth_hull(&other, &b.corners());
                pen_worst = pen_worst.max((c.distance + b.radius + depth).abs());
                if (c.distance + b.radius + depth).abs() > 1e-6 {
                    pen_off += 1;
                }
                penetrating += 1;
            }
        }
    }
    println!(
        "mesh_scene_cuboid_contacts: {total} contacts, {separated} separated distances compared, \
         {penetrating} penetrations ({pen_off} off the hull oracle by > 1e-6, worst \
         {pen_worst:e}); parry cuboid-cuboid distance vs exact oracle worst {parry_worst:e}"
    );
    // Penetration depths come from parry's EPA, which is not exact: on this seed it under-reports
    // 2 of ~430 deep (3–10 cm) penetrations by up to 6 mm against the exact Minkowski-hull depth.
    // Tolerated here (a known parry limitation, not this crate's code), but it must stay rare.
    assert!(
        pen_off * 100 <= penetrating,
        "{pen_off} of {penetrating} penetration depths off"
    );
    assert!(
        separated >= 200 && penetrating >= 20,
        "{separated} separated, {penetrating} penetrating"
    );
}

// ---------------------------------------------------------------------------------------------
// 7. Degenerate input
// ---------------------------------------------------------------------------------------------

/// A zero-size box is a point (or a ball with its radius): its distance to a column is the point's
/// distance to the axis minus `R`, and over the column it is lifted by `z_top − (p_z − √(R² − ρ²))`.
#[test]
fn zero_size_box_is_a_point() {
    let col = Column {
        cx: 0.3,
        cy: -0.2,
        zb: -1.5,
        zt: -0.5,
        rc: 0.015,
    };
    let at = |p: [f64; 3], radius: f64| {
        OrientedBox::new(
            Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
            ),
            Vector3::zeros(),
            radius,
        )
        .unwrap()
    };
    let mut rng = common::Rng(0xC0B0_0007);
    let (mut plain, mut up) = (0, 0);
    for _ in 0..500 {
        // Half the points within rc of the axis horizontally (mostly move-up).
        let w = if rng.below(2) == 0 { 0.05 } else { 0.01 };
        let p = Point3::new(
            col.cx + rng.uniform(-w, w),
            col.cy + rng.uniform(-w, w),
            col.zt + rng.uniform(-0.1, 0.1),
        );
        let radius = rng.uniform(0.0, 0.01);
        let b = at([p.x, p.y, p.z], radius);
        let big_r = col.rc + radius;
        let hit = col.hit(&b, f64::INFINITY).unwrap();
        assert!((hit.point - p).norm() < 1e-12, "{hit:?}");
        let rho = ((p.x - col.cx).powi(2) + (p.y - col.cy).powi(2)).sqrt();
        let dz = (p.z - col.zt).max(0.0);
        let d_axis = (rho * rho + dz * dz).sqrt();
        if d_axis > col.rc {
            plain += 1;
            assert!(!hit.move_up);
            assert!(
                (hit.distance - (d_axis - big_r)).abs() < 1e-12,
                "{hit:?} vs {}",
                d_axis - big_r
            );
        } else {
            up += 1;
            assert!(hit.move_up);
            let delta = col.zt - (p.z - (big_r * big_r - rho * rho).sqrt());
            assert!(
                (hit.distance + delta).abs() < 1e-12,
                "{hit:?} vs {}",
                -delta
            );
        }
    }
    println!("zero_size_box_is_a_point: {plain} plain, {up} move-up");
    assert!(plain >= 100 && up >= 100);
    // Through the environment, too.
    let (env, (r, c)) = {
        let spec = GridSpec {
            origin: [0.0, 0.0],
            cell_size: [0.02, 0.02],
            rows: 10,
            cols: 10,
            floor_z: -0.75,
        };
        let mut map = HeightMap::flat(spec).unwrap();
        map.set_height(4, 6, -0.5).unwrap();
        (
            CapsuleHeightMapEnv::new(map, &CapsuleModelSettings::default()).unwrap(),
            (4, 6),
        )
    };
    let [cx, cy] = env.height_map().cell_center(r, c);
    let b = at([cx + 0.05, cy, -0.55], 0.0);
    let mut out = Vec::new();
    env.contacts(&QueryShape::Cuboid(b), 0.1, &mut out);
    let cont = out
        .iter()
        .find(|x| x.obstacle == r * env.cols() + c)
        .unwrap();
    assert!((cont.distance - (0.05 - env.column_radius())).abs() < 1e-12);
}

/// NaN (or infinite) poses and half extents give no contacts and no panic, in both environments;
/// `OrientedBox::new` rejects them.
#[test]
fn non_finite_boxes_give_no_contacts() {
    let nan = f64::NAN;
    let good_pose = Isometry3::translation(0.55, 0.0, -0.6);
    let h = Vector3::new(0.05, 0.05, 0.05);
    let mut nan_rot = good_pose;
    nan_rot.rotation = UnitQuaternion::new_unchecked(Quaternion::new(nan, 0.0, 0.0, 0.0));
    let bad = [
        (Isometry3::translation(nan, 0.0, -0.6), h, 0.0),
        (Isometry3::translation(0.55, f64::INFINITY, -0.6), h, 0.0),
        (nan_rot, h, 0.0),
        (good_pose, Vector3::new(nan, 0.05, 0.05), 0.0),
        (good_pose, Vector3::new(0.05, f64::INFINITY, 0.05), 0.0),
        (good_pose, Vector3::new(0.05, 0.05, -0.01), 0.0),
        (good_pose, h, nan),
        (good_pose, h, -0.001),
    ];
    let bin = Bin::default();
    let spec = GridSpec::for_bin(&bin, 30, 40).unwrap();
    let map = HeightMap::flat(spec).unwrap();
    let hm = CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
    let (_, boxes) = mesh_pile();
    let mesh = MeshSceneEnv::from_boxes(&boxes, Some(&bin)).unwrap();
    // The valid box does have contacts (the floor), so the empty answers below mean something.
    let valid = OrientedBox::new(good_pose, h, 0.0).unwrap();
    let stale = {
        let mut v = Vec::new();
        hm.contacts(&QueryShape::Cuboid(valid), f64::INFINITY, &mut v);
        assert!(!v.is_empty());
        v
    };
    for (k, (pose, he, radius)) in bad.into_iter().enumerate() {
        assert!(
            OrientedBox::new(pose, he, radius).is_err(),
            "bad box {k} accepted"
        );
        let b = OrientedBox {
            pose,
            half_extents: he,
            radius,
        };
        assert!(!b.is_valid());
        let shape = QueryShape::Cuboid(b);
        assert!(!shape.is_valid());
        let envs: [&dyn CollisionEnv; 2] = [&hm, &mesh];
        for env in envs {
            let mut out = stale.clone(); // stale contents must be cleared
            env.contacts(&shape, f64::INFINITY, &mut out);
            assert!(out.is_empty(), "bad box {k}, {}: {out:?}", env.name());
            let mut scratch = stale.clone();
            assert!(env.closest_contact(&shape, 0.1, &mut scratch).is_none());
        }
        let mut out = stale.clone();
        hm.contacts_brute_force(&shape, f64::INFINITY, &mut out);
        assert!(out.is_empty());
        let mut out = stale.clone();
        mesh.contacts_brute_force(&shape, f64::INFINITY, &mut out);
        assert!(out.is_empty());
    }
    // A NaN max_distance gives nothing either, for a valid box.
    let mut out = stale.clone();
    hm.contacts(&QueryShape::Cuboid(valid), nan, &mut out);
    assert!(out.is_empty());
    mesh.contacts(&QueryShape::Cuboid(valid), nan, &mut out);
    assert!(out.is_empty());
}

// ---------------------------------------------------------------------------------------------
// 8. Buffer reuse
// ---------------------------------------------------------------------------------------------

/// A repeated query into the same `Vec` reuses its buffer: same capacity, same allocation, same
/// contents (weak, but it fails if `contacts` replaces or regrows the buffer per call).
#[test]
fn repeated_query_reuses_the_buffer() {
    let bin = Bin::default();
    let mut rng = common::Rng(0xC0B0_0008);
    let spec = GridSpec::for_bin(&bin, 30, 40).unwrap();
    let pile = random_pile(&mut rng, &bin, 10);
    let map = HeightMap::from_boxes(&pile, &spec).unwrap();
    let hm = CapsuleHeightMapEnv::for_bin(map, &bin, &CapsuleModelSettings::default()).unwrap();
    let (_, boxes) = mesh_pile();
    let mesh = MeshSceneEnv::from_boxes(&boxes, Some(&bin)).unwrap();
    let envs: [&dyn CollisionEnv; 2] = [&hm, &mesh];
    let mut checked = 0;
    for env in envs {
        let mut out = Vec::new();
        for _ in 0..50 {
            let shape = if rng.below(2) == 0 {
                QueryShape::Cuboid(random_query_box(&mut rng, &bin))
            } else {
                QueryShape::Capsule(random_query_capsule(&mut rng, &bin))
            };
            env.contacts(&shape, 0.1, &mut out);
            if out.is_empty() {
                continue;
            }
            let (cap, ptr, first) = (out.capacity(), out.as_ptr(), out.clone());
            env.contacts(&shape, 0.1, &mut out);
            assert_eq!(out, first, "{}", env.name());
            assert_eq!(out.capacity(), cap, "{}: capacity changed", env.name());
            assert_eq!(out.as_ptr(), ptr, "{}: buffer reallocated", env.name());
            checked += 1;
        }
    }
    println!("repeated_query_reuses_the_buffer: {checked} repeated queries");
    assert!(checked >= 40);
}
