//! `cargo xtask learn`: trains the network that estimates the angles from the working image
//! (estimator::Net) on the hand model's own renders, and writes it as a fixture
//! (fixtures/net/hand.net) that database builds embed. Deterministic: the same options
//! give the same bytes on any thread count (`--check` proves it on a short run).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use estimator::NetConfig;
use hand_db::{BuildConfig, NetFile};

use crate::workspace_root;

/// Arguments of `learn`.
#[derive(clap::Args)]
pub struct Args {
    /// Training images (rendered like database entries, from --data-seed).
    #[arg(long, default_value_t = 150_000)]
    samples: usize,
    /// Passes over the training images.
    #[arg(long, default_value_t = NetConfig::default().epochs)]
    epochs: usize,
    /// Seed of the training images (a database seed; the default database uses 1).
    #[arg(long, default_value_t = 2)]
    data_seed: u64,
    /// Seed of the network's initial weights, sample order and augmentation.
    #[arg(long, default_value_t = NetConfig::default().seed)]
    seed: u64,
    /// Where to write the network (default: fixtures/net/hand.net in the workspace).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Output channels of the three convolutions.
    #[arg(long, value_delimiter = ',', default_values_t = NetConfig::default().shape.channels)]
    channels: Vec<usize>,
    /// Units of the dense layer.
    #[arg(long, default_value_t = NetConfig::default().shape.hidden)]
    hidden: usize,
    /// Largest relative scaling of an augmented working image.
    #[arg(long, default_value_t = NetConfig::default().scale)]
    scale: f32,
    /// Largest turn of an augmented working image, degrees.
    #[arg(long, default_value_t = NetConfig::default().turn_deg)]
    turn: f32,
    /// Largest lengthening of an augmented working image along the hand's axis (0: none).
    #[arg(long, default_value_t = NetConfig::default().stretch)]
    stretch: f32,
    /// Largest shift of an augmented working image, pixels.
    #[arg(long, default_value_t = NetConfig::default().shift)]
    shift: f32,
    /// Share of the photo-like training images turned 30–80° about the forearm (the
    /// database's own entries stay within ±30°).
    #[arg(long, default_value_t = hand_db::NET_WIDE_TURNS)]
    wide_turns: f32,
    /// The network reads the hand's shading as well as its mask.
    #[arg(long)]
    shading: bool,
    /// The mask stage's survey side (hlac::MaskConfig::survey_side), for a database built
    /// with `cargo xtask train --survey-side` the same: a network fits one pipeline.
    #[arg(long)]
    survey_side: Option<usize>,
    /// A short run (2,000 images, 2 epochs) written nowhere unless --out is given.
    #[arg(long)]
    quick: bool,
    /// Train twice, on one thread and on two, and fail unless the bytes are identical.
    #[arg(long)]
    check: bool,
}

/// The network trained on `samples` renders with the default build's pipeline, key
/// postures and sampling, but `wide_turns` of its photo-like views turned wide.
fn learn(
    build: &BuildConfig,
    samples: usize,
    data_seed: u64,
    wide_turns: f32,
    config: &NetConfig,
) -> anyhow::Result<NetFile> {
    let sampling = hand_db::Sampling {
        wide_turns,
        ..build.sampling.clone()
    };
    Ok(hand_db::train_net(
        &build.pipeline,
        &sampling,
        &build.postures,
        samples,
        data_seed,
        config,
    )?)
}

pub fn run(args: &Args) -> anyhow::Result<()> {
    let (samples, epochs) = if args.quick {
        (2_000, 2)
    } else {
        (args.samples, args.epochs)
    };
    let [c1, c2, c3] = args.channels[..] else {
        anyhow::bail!("--channels takes three numbers, not {:?}", args.channels);
    };
    let mut build = BuildConfig::new(hand_model::default_postures()?);
    crate::train::set_survey_side(&mut build.pipeline, args.survey_side)?;
    let mut config = NetConfig {
        epochs,
        seed: args.seed,
        scale: args.scale,
        turn_deg: args.turn,
        shift: args.shift,
        stretch: args.stretch,
        // Augmentation errs about the point the working image is measured from.
        centre: build
            .pipeline
            .segment
            .map_or([0.5, 0.5], |s| s.palm.centre_in_square()),
        ..NetConfig::default()
    };
    config.shape.channels = [c1, c2, c3];
    config.shape.hidden = args.hidden;
    config.shape.shading = args.shading;
    if args.check {
        let on = |threads: usize| -> anyhow::Result<Vec<u8>> {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            Ok(pool
                .install(|| learn(&build, samples, args.data_seed, args.wide_turns, &config))?
                .to_bytes())
        };
        let (one, two) = (on(1)?, on(2)?);
        anyhow::ensure!(
            one == two,
            "the network differs between one and two threads: training is not deterministic"
        );
        println!(
            "network of {samples} images × {epochs} epochs: identical on 1 and 2 threads ({} bytes)",
            one.len()
        );
        return Ok(());
    }
    let out = match (&args.out, args.quick) {
        (Some(o), _) => Some(o.clone()),
        (None, false) => Some(workspace_root().join("fixtures/net/hand.net")),
        (None, true) => None,
    };
    // Before the training: a path that cannot be written fails now, not after it.
    if let Some(out) = &out {
        copycat_base::check_output_path(out, false)
            .with_context(|| format!("cannot write {}", out.display()))?;
    }
    let t = Instant::now();
    let file = learn(&build, samples, args.data_seed, args.wide_turns, &config)?;
    if let Some(out) = &out {
        file.save(out)
            .with_context(|| format!("writing {}", out.display()))?;
    }
    println!(
        "trained the network ({} parameters) on {samples} images × {epochs} epochs in {:.1} s{}",
        file.net.shape().parameters(),
        t.elapsed().as_secs_f64(),
        out.map(|o| format!(" -> {}", o.display()))
            .unwrap_or_default()
    );
    Ok(())
}
