//! The CPU features the workspace's SIMD kernels choose between, probed once per process.
//! Every kernel has a portable twin that gives the same bits; this only decides which runs.

use std::sync::OnceLock;

/// The instruction-set extensions the kernels use (all `false` off x86-64).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct CpuFeatures {
    /// AVX2.
    pub avx2: bool,
    /// Fused multiply-add (FMA3).
    pub fma: bool,
    /// AVX-512 Foundation.
    pub avx512f: bool,
    /// AVX-512 byte and word instructions.
    pub avx512bw: bool,
    /// AVX-512 vector neural-network instructions (byte dot products).
    pub avx512vnni: bool,
    /// AVX-512 bit algorithms (byte popcounts).
    pub avx512bitalg: bool,
    /// AVX-512 vector byte manipulation (byte permutes).
    pub avx512vbmi: bool,
}

impl CpuFeatures {
    /// What this CPU has (probed once, then cached).
    pub fn get() -> CpuFeatures {
        static DETECTED: OnceLock<CpuFeatures> = OnceLock::new();
        *DETECTED.get_or_init(detect)
    }

    /// AVX2 and FMA together (what the 8-lane float kernels need).
    pub fn avx2_fma(self) -> bool {
        self.avx2 && self.fma
    }

    /// The extensions present, for reports (`"avx2 fma"`, or `"none"`).
    pub fn describe(self) -> String {
        let names = [
            (self.avx2, "avx2"),
            (self.fma, "fma"),
            (self.avx512f, "avx512f"),
            (self.avx512bw, "avx512bw"),
            (self.avx512vnni, "avx512vnni"),
            (self.avx512bitalg, "avx512bitalg"),
            (self.avx512vbmi, "avx512vbmi"),
        ];
        let present: Vec<&str> = names
            .iter()
            .filter(|(on, _)| *on)
            .map(|(_, n)| *n)
            .collect();
        if present.is_empty() {
            "none".into()
        } else {
            present.join(" ")
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(clippy::incompatible_msrv)]
fn detect() -> CpuFeatures {
    CpuFeatures {
        avx2: std::arch::is_x86_feature_detected!("avx2"),
        fma: std::arch::is_x86_feature_detected!("fma"),
        avx512f: std::arch::is_x86_feature_detected!("avx512f"),
        avx512bw: std::arch::is_x86_feature_detected!("avx512bw"),
        avx512vnni: std::arch::is_x86_feature_detected!("avx512vnni"),
        avx512bitalg: std::arch::is_x86_feature_detected!("avx512bitalg"),
        avx512vbmi: std::arch::is_x86_feature_detected!("avx512vbmi"),
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detect() -> CpuFeatures {
    CpuFeatures::default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_the_standard_probe_and_with_proc_cpuinfo() {
        let f = CpuFeatures::get();
        assert_eq!(f, CpuFeatures::get());
        #[cfg(target_arch = "x86_64")]
        {
            assert_eq!(f.avx2, std::arch::is_x86_feature_detected!("avx2"));
            // The kernel's own view, where it is readable: its flags line names each
            // extension the CPU reports.
            if let Ok(info) = std::fs::read_to_string("/proc/cpuinfo") {
                if let Some(flags) = info.lines().find(|l| l.starts_with("flags")) {
                    let has = |n: &str| flags.split_whitespace().any(|w| w == n);
                    assert_eq!(f.avx2, has("avx2"));
                    assert_eq!(f.fma, has("fma"));
                    assert_eq!(f.avx512f, has("avx512f"));
                    assert_eq!(f.avx512bw, has("avx512bw"));
                }
            }
        }
        let d = f.describe();
        assert_eq!(d == "none", !(f.avx2 || f.fma || f.avx512f || f.avx512bw));
    }
}
