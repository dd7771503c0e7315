//! Rendering speed: one 320×240 frame (database look, a camera-like look and a photo-like
//! look) and one 100×100 photo-framed frame (2×2 rays a pixel, photo-like look).
//! The batch figure (15,000 frames on 2 cores) comes from `examples/batch.rs`.

// criterion_group! expands to an undocumented public function.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use hand_model::{HandShape, default_postures};
use hand_render::{Appearance, Frame, RenderConfig, Renderer};

fn bench_render(c: &mut Criterion) {
    let postures = default_postures().expect("compiled-in postures parse");
    let renderer = Renderer::new(RenderConfig::default());
    let shape = HandShape::default();
    let look = Appearance::database();
    let mut frame = Frame::new(320, 240);
    let mut i = 0usize;
    c.bench_function("render_320x240_database", |b| {
        b.iter(|| {
            let p = &postures[i % postures.len()].pose;
            i += 1;
            renderer.render_into(p, &shape, &look, &mut frame);
            std::hint::black_box(&frame);
        })
    });
    let cam_look = Appearance::sample(3, 1);
    c.bench_function("render_320x240_camera_like", |b| {
        b.iter(|| {
            let p = &postures[i % postures.len()].pose;
            i += 1;
            renderer.render_into(p, &shape, &cam_look, &mut frame);
            std::hint::black_box(&frame);
        })
    });
    let photo_look = Appearance::photo_like(3, 1);
    c.bench_function("render_320x240_photo_like", |b| {
        b.iter(|| {
            let p = &postures[i % postures.len()].pose;
            i += 1;
            renderer.render_into(p, &shape, &photo_look, &mut frame);
            std::hint::black_box(&frame);
        })
    });
    let photo = Renderer::new(RenderConfig::photo());
    c.bench_function("render_100x100_photo_2x2", |b| {
        b.iter(|| {
            let p = &postures[i % postures.len()].pose;
            i += 1;
            photo.render_into(p, &shape, &photo_look, &mut frame);
            std::hint::black_box(&frame);
        })
    });
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
