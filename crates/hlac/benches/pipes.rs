//! How fast this CPU runs the instructions that bound the HLAC kernels and the network: the
//! throughput of one kind of vector instruction at a time, and the clock.
//!
//! - Each loop turn runs eight of one kind into registers 0–7, so none waits on another's
//!   result. (`vfmadd231ps` adds into its destination: eight chains, more than its latency
//!   needs to keep the units busy.)
//! - The clock comes from a chain of dependent scalar adds, one a cycle on every x86-64
//!   core.
//! - `vpmaddwd_with_vfmadd231ps_ymm` runs four of each a turn. It takes as long as the four
//!   integer multiplies alone where the two kinds use different units.
//! - `vperm2i128`, `vinserti128` and `vextracti128` move data across a register's 128-bit
//!   halves, which costs more on CPUs whose vector units are 128 bits wide.
//!
//! Each measured call runs 1,000 turns, 8,000 instructions: criterion's time over 8,000 is
//! one instruction's time when nothing else runs, and the clock's throughput (`elem/s`) is
//! the frequency. A kernel that needs `n` instructions of one kind cannot take less than
//! `n` times that. `docs/speed.md` ("Stop 36", "Stop 37") reads them so.
//!
//! On a CPU other than x86-64 this bench has nothing to run.

use criterion::{Criterion, criterion_main};

/// Loop turns per measured call.
#[cfg(target_arch = "x86_64")]
const TURNS: u64 = 1000;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::TURNS;
    use criterion::{Criterion, Throughput, black_box};
    use std::arch::asm;

    /// An `unsafe fn $name(turns)` that runs `turns` (at least 1) turns of the eight
    /// instructions given, into registers 0–7 from registers 8 and 9 (zeroed: the values
    /// do not matter to these instructions' speed).
    macro_rules! turns {
        ($(#[$doc:meta])* $name:ident, $($ins:expr),+ $(,)?) => {
            $(#[$doc])*
            ///
            /// # Safety
            /// The CPU must have AVX2 and FMA.
            #[inline(never)]
            unsafe fn $name(turns: u64) {
                debug_assert!(turns > 0);
                // SAFETY: the caller's contract gives the instructions; the asm writes
                // only the vector registers it declares clobbered and the loop counter,
                // and touches no memory.
                unsafe {
                    asm!(
                        "vpxor ymm8, ymm8, ymm8",
                        "vpxor ymm9, ymm9, ymm9",
                        "2:",
                        $($ins,)+
                        "dec {n}",
                        "jnz 2b",
                        n = inout(reg) turns => _,
                        out("ymm0") _, out("ymm1") _, out("ymm2") _, out("ymm3") _,
                        out("ymm4") _, out("ymm5") _, out("ymm6") _, out("ymm7") _,
                        out("ymm8") _, out("ymm9") _,
                        options(nostack, nomem),
                    );
                }
            }
        };
    }

    /// [`turns!`] of eight independent `$op`s (`$reg`: `ymm` or `xmm`), from register 8
    /// and `$last` (register 9, or an immediate).
    macro_rules! eight {
        ($name:ident, $op:literal, $reg:literal, $last:literal) => {
            turns!(
                /// Eight independent instructions of one kind a turn.
                $name,
                concat!($op, " ", $reg, "0, ", $reg, "8, ", $last),
                concat!($op, " ", $reg, "1, ", $reg, "8, ", $last),
                concat!($op, " ", $reg, "2, ", $reg, "8, ", $last),
                concat!($op, " ", $reg, "3, ", $reg, "8, ", $last),
                concat!($op, " ", $reg, "4, ", $reg, "8, ", $last),
                concat!($op, " ", $reg, "5, ", $reg, "8, ", $last),
                concat!($op, " ", $reg, "6, ", $reg, "8, ", $last),
                concat!($op, " ", $reg, "7, ", $reg, "8, ", $last),
            );
        };
    }

    eight!(maddwd_ymm, "vpmaddwd", "ymm", "ymm9");
    eight!(maddwd_xmm, "vpmaddwd", "xmm", "xmm9");
    eight!(mullw_ymm, "vpmullw", "ymm", "ymm9");
    eight!(fmadd_ymm, "vfmadd231ps", "ymm", "ymm9");
    eight!(shufb_ymm, "vpshufb", "ymm", "ymm9");
    eight!(srlw_ymm, "vpsrlw", "ymm", "4");
    eight!(and_ymm, "vpand", "ymm", "ymm9");
    eight!(addb_ymm, "vpaddb", "ymm", "ymm9");
    // Moves across the 128-bit halves, which the binary counter's lane sums once used.
    eight!(perm2i128_ymm, "vperm2i128", "ymm", "ymm9, 0x31");
    eight!(inserti128_ymm, "vinserti128", "ymm", "xmm9, 1");
    turns!(
        /// Eight independent `vextracti128` (high half) a turn.
        extracti128_ymm,
        "vextracti128 xmm0, ymm8, 1",
        "vextracti128 xmm1, ymm8, 1",
        "vextracti128 xmm2, ymm8, 1",
        "vextracti128 xmm3, ymm8, 1",
        "vextracti128 xmm4, ymm8, 1",
        "vextracti128 xmm5, ymm8, 1",
        "vextracti128 xmm6, ymm8, 1",
        "vextracti128 xmm7, ymm8, 1",
    );

    turns!(
        /// Four `vpmaddwd` and four `vfmadd231ps` a turn: as fast as the four multiplies
        /// alone where the two kinds run on different units.
        maddwd_with_fmadd,
        "vpmaddwd ymm0, ymm8, ymm9",
        "vfmadd231ps ymm1, ymm8, ymm9",
        "vpmaddwd ymm2, ymm8, ymm9",
        "vfmadd231ps ymm3, ymm8, ymm9",
        "vpmaddwd ymm4, ymm8, ymm9",
        "vfmadd231ps ymm5, ymm8, ymm9",
        "vpmaddwd ymm6, ymm8, ymm9",
        "vfmadd231ps ymm7, ymm8, ymm9",
    );

    /// Eight dependent scalar adds a turn (`turns` at least 1): one a cycle, so adds per
    /// second = the clock.
    #[inline(never)]
    fn add_chain(turns: u64) -> u64 {
        assert!(turns > 0);
        let mut x = 0u64;
        // SAFETY: plain integer instructions on the two registers declared.
        unsafe {
            asm!(
                "2:",
                "add {x}, 1", "add {x}, 1", "add {x}, 1", "add {x}, 1",
                "add {x}, 1", "add {x}, 1", "add {x}, 1", "add {x}, 1",
                "dec {n}",
                "jnz 2b",
                x = inout(reg) x,
                n = inout(reg) turns => _,
                options(nostack, nomem),
            );
        }
        x
    }

    /// A bench's name and its loop (which needs AVX2 and FMA).
    type Kind = (&'static str, unsafe fn(u64));

    pub(super) fn benches(c: &mut Criterion) {
        let mut g = c.benchmark_group("pipes");
        g.throughput(Throughput::Elements(8 * TURNS));
        g.bench_function("clock/dependent_adds", |b| {
            b.iter(|| black_box(add_chain(black_box(TURNS))))
        });
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            eprintln!("pipes: this CPU has no AVX2 and FMA; only the clock is measured");
            g.finish();
            return;
        }
        let kinds: [Kind; 12] = [
            ("vpmaddwd_ymm", maddwd_ymm),
            ("vpmaddwd_xmm", maddwd_xmm),
            ("vpmullw_ymm", mullw_ymm),
            ("vfmadd231ps_ymm", fmadd_ymm),
            ("vpmaddwd_with_vfmadd231ps_ymm", maddwd_with_fmadd),
            ("vpshufb_ymm", shufb_ymm),
            ("vpsrlw_ymm", srlw_ymm),
            ("vpand_ymm", and_ymm),
            ("vpaddb_ymm", addb_ymm),
            ("vperm2i128_ymm", perm2i128_ymm),
            ("vinserti128_ymm", inserti128_ymm),
            ("vextracti128_ymm", extracti128_ymm),
        ];
        for (name, run) in kinds {
            // SAFETY: AVX2 and FMA were checked just above.
            g.bench_function(name, |b| b.iter(|| unsafe { run(black_box(TURNS)) }));
        }
        g.finish();
    }
}

fn benches(c: &mut Criterion) {
    #[cfg(target_arch = "x86_64")]
    x86::benches(c);
    #[cfg(not(target_arch = "x86_64"))]
    let _ = c;
}

// The macro's function has no doc comment of its own.
#[allow(missing_docs)]
mod group {
    criterion::criterion_group!(pipes, super::benches);
}
use group::pipes;
criterion_main!(pipes);
