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

/// Which CPU this is, as Linux's `/proc/cpuinfo` names it. A timing holds for one CPU, and
/// the model name alone often does not tell generations apart (every AMD EPYC reads "AMD
/// EPYC" in a VM); the family and model numbers do (on AMD, family 23 is Zen to Zen 2,
/// family 25 Zen 3 and Zen 4).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CpuModel {
    /// `model name`, e.g. "AMD EPYC" (empty when absent).
    pub name: String,
    /// `vendor_id`, e.g. "AuthenticAMD" (empty when absent).
    pub vendor: String,
    /// `cpu family`.
    pub family: u32,
    /// `model`.
    pub model: u32,
}

impl CpuModel {
    /// This machine's CPU, from `/proc/cpuinfo`; `None` where that is unreadable (not
    /// Linux) or names no family and model (ARM kernels report other fields).
    pub fn get() -> Option<CpuModel> {
        std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|text| Self::parse(&text))
    }

    /// The first processor's entry of a `/proc/cpuinfo` text; `None` unless it gives both
    /// `cpu family` and `model` as numbers.
    pub fn parse(text: &str) -> Option<CpuModel> {
        let (mut name, mut vendor, mut family, mut model) =
            (String::new(), String::new(), None, None);
        // Entries are separated by a blank line: the first processor's is enough.
        for line in text.lines().take_while(|l| !l.trim().is_empty()) {
            let Some((key, value)) = line.split_once(':') else {
                continue;
            };
            let value = value.trim();
            match key.trim() {
                "model name" => name = value.to_string(),
                "vendor_id" => vendor = value.to_string(),
                "cpu family" => family = value.parse().ok(),
                "model" => model = value.parse().ok(),
                _ => {}
            }
        }
        Some(CpuModel {
            name,
            vendor,
            family: family?,
            model: model?,
        })
    }

    /// For reports: `AMD EPYC (AuthenticAMD family 23, model 1)`.
    pub fn describe(&self) -> String {
        let name = if self.name.is_empty() {
            "unnamed CPU"
        } else {
            &self.name
        };
        let vendor = if self.vendor.is_empty() {
            String::new()
        } else {
            format!("{} ", self.vendor)
        };
        format!(
            "{name} ({vendor}family {}, model {})",
            self.family, self.model
        )
    }
}

/// This machine's CPU and the SIMD extensions the kernels may use, for reports of timings:
/// `AMD EPYC (AuthenticAMD family 23, model 1); avx2 fma`, or `unknown CPU; none`.
pub fn describe_machine() -> String {
    let cpu = CpuModel::get().map_or_else(|| "unknown CPU".to_string(), |c| c.describe());
    format!("{cpu}; {}", CpuFeatures::get().describe())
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

    /// The first lines of a Zen 1 EPYC's `/proc/cpuinfo` in a KVM guest (two processors).
    const ZEN1: &str = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 23\n\
        model\t\t: 1\nmodel name\t: AMD EPYC\nstepping\t: 2\ncpu MHz\t\t: 1996.248\n\
        flags\t\t: fpu avx2 fma\n\nprocessor\t: 1\nvendor_id\t: GenuineIntel\n\
        cpu family\t: 6\nmodel\t\t: 85\nmodel name\t: other\n";

    #[test]
    fn the_first_processor_s_family_and_model_are_read() {
        let c = CpuModel::parse(ZEN1).unwrap();
        assert_eq!(
            c,
            CpuModel {
                name: "AMD EPYC".into(),
                vendor: "AuthenticAMD".into(),
                family: 23,
                model: 1,
            }
        );
        assert_eq!(c.describe(), "AMD EPYC (AuthenticAMD family 23, model 1)");
    }

    #[test]
    fn an_entry_without_family_or_model_gives_none() {
        // An ARM kernel's fields, a truncated entry, text that is not cpuinfo at all.
        let arm = "processor\t: 0\nBogoMIPS\t: 50.00\nCPU implementer\t: 0x41\nCPU part\t: 0xd08\n";
        assert_eq!(CpuModel::parse(arm), None);
        assert_eq!(CpuModel::parse("cpu family\t: 25\n"), None);
        assert_eq!(CpuModel::parse("cpu family\t: x\nmodel\t: 1\n"), None);
        assert_eq!(CpuModel::parse(""), None);
        // Only the first entry counts: a family in the second does not complete the first.
        assert_eq!(CpuModel::parse("model\t: 1\n\ncpu family\t: 25\n"), None);
        // Missing names are described, not refused.
        let bare = CpuModel::parse("cpu family : 6\nmodel : 151\n").unwrap();
        assert_eq!(bare.describe(), "unnamed CPU (family 6, model 151)");
    }

    #[test]
    fn the_machine_is_described_with_its_extensions() {
        let d = describe_machine();
        assert!(d.ends_with(&CpuFeatures::get().describe()), "{d}");
        if let Some(c) = CpuModel::get() {
            assert!(d.starts_with(&c.describe()), "{d}");
        }
    }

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
