//! Perception benchmark: the whole step from a 640 × 480 frame (millimetre depth and colour) to
//! the target box's size and pose, on a settled bin of 60 boxes (the budget is ≤ 30 ms on one
//! core).
//!
//! Run: `cargo bench -p bomp-environments --bench perception`.

use std::hint::black_box;
use std::time::Duration;

use bomp_environments::perception::{Perception, PerceptionSettings};
use bomp_environments::sim::{BinSimulation, BoxType, DropSettings, PAPER_BOX_SIZES};
use bomp_environments::{depth_to_mm, render_rgbd, Bin, Camera};
use criterion::{criterion_group, criterion_main, Criterion};

fn perception(c: &mut Criterion) {
    let bin = Bin::default();
    let cam = Camera::overhead(&bin);
    let settings = DropSettings {
        box_types: PAPER_BOX_SIZES
            .iter()
            .map(|&size| BoxType {
                size,
                min_count: 15,
                max_count: 15,
            })
            .collect(),
        ..DropSettings::default()
    };
    let boxes = BinSimulation::fill(&bin, &settings, 1).unwrap().boxes();
    let frame = render_rgbd(&boxes, Some(&bin), &cam).unwrap();
    let depth: Vec<u16> = frame.depth.iter().map(|&d| depth_to_mm(d)).collect();
    let p = Perception::new(PerceptionSettings::default()).unwrap();
    let got = p.perceive(&depth, Some(&frame.rgb), &cam, &bin).unwrap();
    eprintln!(
        "perceived {:?} ({} mask pixels, {} faces)",
        got.detection.target.size, got.detection.mask_pixels, got.detection.target.faces_seen
    );
    let mut group = c.benchmark_group("perception");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(5));
    group.bench_function("frame_to_box_pose_60_boxes", |b| {
        b.iter(|| {
            black_box(
                p.perceive(black_box(&depth), Some(&frame.rgb), &cam, &bin)
                    .unwrap(),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, perception);
criterion_main!(benches);
