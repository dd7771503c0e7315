//! What reading a Y4M stream costs per 320×240 frame: parsing the `FRAME` line and copying
//! the planes in, grey (mono, what the fixture is) and colour (4:2:0, what `ffmpeg -f
//! yuv4mpegpipe -pix_fmt yuv420p` sends: kept planar). The stream is in memory, so the
//! figure is the reader's own cost, not the disk's. Then the whole-frame conversion to RGB
//! alone (what reading cost before frames stayed planar; the pipeline's cost on planar and
//! RGB frames is in `cargo bench -p hlac`, `yuv420_320x240`).

// criterion_group! expands to an undocumented public function.
#![allow(missing_docs)]

use camera::{Chroma, Frame, FrameSource, Y4mHeader, Y4mReader, Y4mWriter};
use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};

const W: usize = 320;
const H: usize = 240;
const FRAMES: usize = 64;

fn stream(chroma: Chroma) -> Vec<u8> {
    let header = Y4mHeader::new(W, H, chroma, Some((30, 1)));
    let len = chroma.frame_len(W, H);
    let mut w = Y4mWriter::with_header(Vec::new(), header).unwrap();
    let planes: Vec<u8> = (0..len).map(|i| (i * 31 % 251) as u8).collect();
    for _ in 0..FRAMES {
        w.write_planes(&planes).unwrap();
    }
    w.into_inner().unwrap()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("y4m_320x240");
    g.throughput(Throughput::Elements(FRAMES as u64));
    for (name, chroma) in [("mono", Chroma::Mono), ("c420", Chroma::C420)] {
        let bytes = stream(chroma);
        let mut frame = Frame::default();
        // FRAMES frames per iteration (criterion's time / FRAMES is the figure per frame);
        // the reader is rebuilt (its header parsed) outside the timed part.
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || Y4mReader::new(&bytes[..], "bench").unwrap(),
                |r| {
                    for _ in 0..FRAMES {
                        assert!(r.next_into(&mut frame).unwrap());
                    }
                },
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
    // The conversion alone, one frame.
    let planes: Vec<u8> = (0..Chroma::C420.frame_len(W, H))
        .map(|i| (i * 31 % 251) as u8)
        .collect();
    let mut rgb = vec![0u8; 3 * W * H];
    c.bench_function("c420_to_rgb_conversion_only_320x240", |b| {
        b.iter(|| camera::y4m::planes_to_rgb(&planes, W, H, Chroma::C420, false, &mut rgb))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
