//! Helpers for the build scripts of crates with AVX-512 kernels (a build dependency).

use std::process::Command;

/// The rustc release whose AVX-512 intrinsics are stable.
pub const AVX512_STABLE_MINOR: u32 = 89;

/// The minor version of the compiler cargo builds with (`$RUSTC --version`), if it can be read.
pub fn rustc_minor() -> Option<u32> {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(rustc).arg("--version").output().ok()?;
    let version = String::from_utf8(out.stdout).ok()?;
    parse_minor(&version)
}

/// The minor version in `rustc 1.95.0 (…)`.
pub fn parse_minor(version: &str) -> Option<u32> {
    version
        .split_whitespace()
        .nth(1)?
        .split('.')
        .nth(1)?
        .parse()
        .ok()
}

/// Declares the cfg `name` and sets it when the compiler's AVX-512 intrinsics are stable
/// (Rust 1.89); older compilers, down to the workspace's rust-version, build the other
/// kernels alone. Call from `build.rs`.
pub fn emit_avx512_cfg(name: &str) {
    println!("cargo::rustc-check-cfg=cfg({name})");
    println!("cargo::rerun-if-env-changed=RUSTC");
    if rustc_minor().is_some_and(|m| m >= AVX512_STABLE_MINOR) {
        println!("cargo::rustc-cfg={name}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_minor_version() {
        assert_eq!(parse_minor("rustc 1.95.0 (59807616e 2026-04-14)"), Some(95));
        assert_eq!(parse_minor("rustc 1.85.1"), Some(85));
        assert_eq!(parse_minor("rustc"), None);
        assert_eq!(parse_minor("rustc 1.x.0"), None);
    }
}
