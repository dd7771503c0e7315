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
    /// What the kernels may use: what this CPU has, within the limit `COPYCAT_SIMD` sets
    /// ([`SimdLimit`]); probed once, then cached. An invalid `COPYCAT_SIMD` is reported once
    /// on standard error and sets no limit (every kernel gives the same bits anyway).
    pub fn get() -> CpuFeatures {
        static LIMITED: OnceLock<CpuFeatures> = OnceLock::new();
        *LIMITED.get_or_init(|| match SimdLimit::from_env() {
            Ok(Some(limit)) => Self::detected().limited(limit),
            Ok(None) => Self::detected(),
            Err(e) => {
                eprintln!("warning: {e}; every extension this CPU has is used");
                Self::detected()
            }
        })
    }

    /// What this CPU has, whatever `COPYCAT_SIMD` says (probed once, then cached).
    pub fn detected() -> CpuFeatures {
        static DETECTED: OnceLock<CpuFeatures> = OnceLock::new();
        *DETECTED.get_or_init(detect)
    }

    /// These features without the ones above `limit`: never one they lack.
    pub fn limited(self, limit: SimdLimit) -> CpuFeatures {
        let avx512 = limit >= SimdLimit::Avx512;
        let avx2 = limit >= SimdLimit::Avx2;
        CpuFeatures {
            avx2: self.avx2 && avx2,
            fma: self.fma && avx2,
            avx512f: self.avx512f && avx512,
            avx512bw: self.avx512bw && avx512,
            avx512vnni: self.avx512vnni && avx512,
            avx512bitalg: self.avx512bitalg && avx512,
            avx512vbmi: self.avx512vbmi && avx512,
        }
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

/// The most the SIMD kernels may use, set by the environment variable `COPYCAT_SIMD`
/// (`portable`, `avx2` or `avx512`; unset or empty: no limit): to time or check the kernels
/// a CPU without AVX-512 runs on one that has it, or the portable code on any CPU. Every
/// kernel gives the portable code's bits, so a limit changes speed, never a result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdLimit {
    /// No SIMD extension: the portable code (what the compiler makes of it).
    Portable,
    /// AVX2 and FMA, no AVX-512.
    Avx2,
    /// Everything up to AVX-512: no limit on today's kernels.
    Avx512,
}

impl SimdLimit {
    /// The environment variable that sets the limit.
    pub const VAR: &'static str = "COPYCAT_SIMD";

    /// The limit a value of [`Self::VAR`] names (surrounding blanks and case ignored).
    pub fn parse(value: &str) -> Result<SimdLimit, SimdLimitError> {
        match value.trim().to_ascii_lowercase().as_str() {
            "portable" => Ok(SimdLimit::Portable),
            "avx2" => Ok(SimdLimit::Avx2),
            "avx512" => Ok(SimdLimit::Avx512),
            _ => Err(SimdLimitError {
                value: value.to_string(),
            }),
        }
    }

    /// The limit [`Self::VAR`] sets in this process's environment: `None` when it is unset
    /// or blank.
    pub fn from_env() -> Result<Option<SimdLimit>, SimdLimitError> {
        match std::env::var(Self::VAR) {
            Ok(v) if v.trim().is_empty() => Ok(None),
            Ok(v) => Self::parse(&v).map(Some),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(v)) => Err(SimdLimitError {
                value: v.to_string_lossy().into_owned(),
            }),
        }
    }

    /// The value of [`Self::VAR`] that names this limit.
    pub fn name(self) -> &'static str {
        match self {
            SimdLimit::Portable => "portable",
            SimdLimit::Avx2 => "avx2",
            SimdLimit::Avx512 => "avx512",
        }
    }
}

/// A value of `COPYCAT_SIMD` that names no [`SimdLimit`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimdLimitError {
    /// The value as given.
    pub value: String,
}

impl std::fmt::Display for SimdLimitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}={:?} names no SIMD limit: expected portable, avx2 or avx512",
            SimdLimit::VAR,
            self.value
        )
    }
}

impl std::error::Error for SimdLimitError {}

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
/// When `COPYCAT_SIMD` holds back an extension the CPU has, the report says so:
/// `...; avx2 fma (COPYCAT_SIMD=avx2)`.
pub fn describe_machine() -> String {
    let cpu = CpuModel::get().map_or_else(|| "unknown CPU".to_string(), |c| c.describe());
    let used = CpuFeatures::get();
    let limit = match SimdLimit::from_env() {
        Ok(Some(limit)) if used != CpuFeatures::detected() => {
            format!(" ({}={})", SimdLimit::VAR, limit.name())
        }
        _ => String::new(),
    };
    format!("{cpu}; {}{limit}", used.describe())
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
        let used = CpuFeatures::get().describe();
        // A limit that holds something back is named after the extensions.
        assert!(
            d.ends_with(&used) || d.contains(&format!("{used} ({}=", SimdLimit::VAR)),
            "{d}"
        );
        if let Some(c) = CpuModel::get() {
            assert!(d.starts_with(&c.describe()), "{d}");
        }
    }

    #[test]
    fn the_limit_s_names_parse_and_others_are_refused_with_the_value() {
        for limit in [SimdLimit::Portable, SimdLimit::Avx2, SimdLimit::Avx512] {
            assert_eq!(SimdLimit::parse(limit.name()), Ok(limit));
        }
        assert_eq!(SimdLimit::parse(" AVX2\n"), Ok(SimdLimit::Avx2));
        for bad in ["", "avx", "avx-512", "sse4.2", "native"] {
            let e = SimdLimit::parse(bad).unwrap_err();
            assert_eq!(e.value, bad);
            let text = e.to_string();
            assert!(text.starts_with("COPYCAT_SIMD="), "{text}");
            assert!(text.contains("portable, avx2 or avx512"), "{text}");
        }
    }

    #[test]
    fn the_process_s_features_are_the_detected_ones_within_its_limit() {
        let want = match SimdLimit::from_env() {
            Ok(Some(limit)) => CpuFeatures::detected().limited(limit),
            _ => CpuFeatures::detected(),
        };
        assert_eq!(CpuFeatures::get(), want);
    }

    proptest::proptest! {
        /// A limit only takes extensions away, and exactly those above it: AVX2 keeps
        /// AVX2 and FMA and drops AVX-512, portable drops everything, AVX-512 keeps all.
        #[test]
        fn a_limit_only_takes_away_what_lies_above_it(bits: [bool; 7]) {
            let f = CpuFeatures {
                avx2: bits[0],
                fma: bits[1],
                avx512f: bits[2],
                avx512bw: bits[3],
                avx512vnni: bits[4],
                avx512bitalg: bits[5],
                avx512vbmi: bits[6],
            };
            proptest::prop_assert_eq!(f.limited(SimdLimit::Avx512), f);
            proptest::prop_assert_eq!(f.limited(SimdLimit::Portable), CpuFeatures::default());
            let avx2 = f.limited(SimdLimit::Avx2);
            proptest::prop_assert_eq!(
                avx2,
                CpuFeatures { avx2: f.avx2, fma: f.fma, ..CpuFeatures::default() }
            );
            // Limits nest: the lower of two is what both give.
            for (a, b) in [
                (SimdLimit::Avx512, SimdLimit::Avx2),
                (SimdLimit::Avx2, SimdLimit::Portable),
            ] {
                proptest::prop_assert_eq!(f.limited(a).limited(b), f.limited(b));
            }
        }
    }

    #[test]
    fn agrees_with_the_standard_probe_and_with_proc_cpuinfo() {
        let f = CpuFeatures::detected();
        assert_eq!(f, CpuFeatures::detected());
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
