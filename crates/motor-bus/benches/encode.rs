//! Encoding one MIT command frame for each of 22 joints (target: ≤ 1 µs in all).

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use motor_bus::CanFrame;
use motor_bus::config::{MitRanges, Span};
use motor_bus::protocol::mit::{self, MitMotor};
use motor_bus::protocol::{MotorCommand, MotorProtocol};

const AK80_9: MitRanges = MitRanges {
    position: Span::new(-12.5, 12.5),
    velocity: Span::new(-50.0, 50.0),
    kp: Span::new(0.0, 500.0),
    kd: Span::new(0.0, 5.0),
    torque: Span::new(-18.0, 18.0),
};

fn bench(c: &mut Criterion) {
    let cmds: Vec<MotorCommand> = (0..22)
        .map(|i| MotorCommand {
            position: 0.05 * i as f32 - 0.5,
            velocity: 0.3 * i as f32 - 3.0,
            kp: 10.0 + i as f32,
            kd: 0.3,
            torque_ff: 0.0,
        })
        .collect();
    let codec = mit::MitCodec::new(&AK80_9);
    c.bench_function("mit_encode_22_frames", |b| {
        let mut out = [[0u8; 8]; 22];
        b.iter(|| {
            for (o, cmd) in out.iter_mut().zip(black_box(&cmds)) {
                *o = codec.encode(cmd).unwrap_or([0; 8]);
            }
            black_box(&out);
        })
    });
    c.bench_function("mit_encode_22_frames_reference", |b| {
        let mut out = [[0u8; 8]; 22];
        b.iter(|| {
            for (o, cmd) in out.iter_mut().zip(black_box(&cmds)) {
                *o = mit::encode_command(&AK80_9, cmd).unwrap_or([0; 8]);
            }
            black_box(&out);
        })
    });
    let mut motors: Vec<MitMotor> = (1..=22)
        .map(|id| MitMotor::new(id, 0x7F, "AK80-9", AK80_9))
        .collect();
    c.bench_function("mit_motor_encode_22_frames_into_vec", |b| {
        let mut out: Vec<CanFrame> = Vec::with_capacity(22);
        b.iter(|| {
            out.clear();
            for (m, cmd) in motors.iter_mut().zip(black_box(&cmds)) {
                let _ = m.encode_command(cmd, &mut out);
            }
            black_box(&out);
        })
    });
}

#[allow(missing_docs)] // the macro generates an undocumented function
mod group {
    use super::*;
    criterion_group!(benches, bench);
}

criterion_main!(group::benches);
