//! Prints the HLAC features of an image as one comma-separated line.
//!
//! ```text
//! cargo run --release -p hlac --example hlac -- [--binary] [--raw] [--kernel NAME] IMAGE
//! ```
//!
//! Without `--raw` the image (any size, PNG/JPEG/PGM, converted to grey) goes through the
//! default pipeline: eq. (1) reduction to 64×64, contour, binary HLAC. `--raw` takes a 64×64
//! image as it is: grey HLAC (`f = pixel / 255`), or with `--binary` non-zero = 1, with the
//! kernel `--kernel` names (`portable`, `avx2`, `avx512`; default: the best this CPU has).

use anyhow::{Context, bail};
use hlac::{FeaturePipeline, GrayView, Hlac, HlacConfig, Kernel, PipelineConfig};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage: hlac [--binary] [--raw] [--kernel NAME] IMAGE\n\
  --raw          take a 64x64 image as it is (no reduction, no contour)\n\
  --binary       with --raw: binary HLAC (non-zero = 1) instead of grey\n\
  --kernel NAME  with --raw: portable, avx2 or avx512 (default: the best this CPU has)";

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // The message chain, without a backtrace: these are user errors.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<()> {
    let mut binary = false;
    let mut raw = false;
    let mut kernel: Option<Kernel> = None;
    let mut path: Option<PathBuf> = None;
    let mut args = std::env::args_os().skip(1);
    while let Some(arg) = args.next() {
        match arg.to_str() {
            Some("--binary") => binary = true,
            Some("--raw") => raw = true,
            Some("--kernel") => {
                let name = args.next().unwrap_or_default();
                let name = name.to_string_lossy();
                let Some(k) = Kernel::ALL.into_iter().find(|k| k.name() == name) else {
                    let names: Vec<&str> = Kernel::ALL.iter().map(|k| k.name()).collect();
                    bail!(
                        "unknown kernel {name:?} (one of {})\n{USAGE}",
                        names.join(", ")
                    );
                };
                kernel = Some(k);
            }
            Some("-h" | "--help") => {
                println!("{USAGE}");
                return Ok(());
            }
            Some(s) if s.starts_with("--") => bail!("unknown option {s}\n{USAGE}"),
            _ if path.is_some() => bail!("more than one IMAGE given\n{USAGE}"),
            _ => path = Some(PathBuf::from(arg)),
        }
    }
    let Some(path) = path else {
        bail!("no IMAGE given\n{USAGE}");
    };
    if binary && !raw {
        bail!(
            "--binary applies to --raw images only (the pipeline's contour is always binary)\n{USAGE}"
        );
    }
    if kernel.is_some() && !raw {
        bail!("--kernel applies to --raw images only\n{USAGE}");
    }
    let img = image::ImageReader::open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?
        .with_guessed_format()
        .with_context(|| format!("cannot read {}", path.display()))?
        .decode()
        .with_context(|| format!("cannot decode {} as PNG, JPEG or PGM", path.display()))?
        .into_luma8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let view = GrayView::new(img.as_raw(), w, h)?;
    let mut features = Vec::new();
    if raw {
        if (w, h) != (64, 64) {
            bail!(
                "{}: --raw needs a 64x64 image, this one is {w}x{h}",
                path.display()
            );
        }
        let mut hlac = Hlac::new(HlacConfig::default())?;
        if let Some(k) = kernel {
            hlac.set_kernel(k)?;
        }
        features.resize(hlac.feature_len(), 0.0);
        if binary {
            hlac.binary(view, &mut features)?;
        } else {
            hlac.grey(view, &mut features)?;
        }
    } else {
        let mut pipeline = FeaturePipeline::new(PipelineConfig::default())?;
        features.resize(pipeline.feature_len(), 0.0);
        pipeline
            .features(view, &mut features)
            .with_context(|| format!("{}: features", path.display()))?;
    }
    let mut line = String::with_capacity(features.len() * 8);
    for (i, v) in features.iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        write!(line, "{v}")?;
    }
    println!("{line}");
    Ok(())
}
