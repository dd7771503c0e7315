//! `copycat db build` and `copycat db info`, and the demo's build-on-first-use.

use std::path::Path;

use anyhow::{Context, Result};
use hand_db::{BuildConfig, Database};

use crate::commands::DbCommand;

/// Runs a `copycat db` subcommand.
pub fn run(cmd: &DbCommand) -> Result<()> {
    match cmd {
        DbCommand::Build {
            entries,
            seed,
            out,
            create_dirs,
            postures,
        } => {
            let postures = match postures {
                Some(p) => hand_model::load_postures(p)?,
                None => hand_model::default_postures()?,
            };
            build(out, *entries, *seed, postures, *create_dirs)?;
            Ok(())
        }
        DbCommand::Info { path } => {
            let db = Database::load(path)?;
            print_info(path, &db)
        }
    }
}

/// Builds a database with the given size and seed and writes it atomically to `out`. The
/// output path is checked first (a build of a million entries takes a quarter of an hour);
/// its directory is created only with `create_dirs`.
pub fn build(
    out: &Path,
    entries: usize,
    seed: u64,
    postures: Vec<hand_model::KeyPosture>,
    create_dirs: bool,
) -> Result<Database> {
    copycat_base::check_output_path(out, create_dirs)
        .with_context(|| format!("cannot write {}", out.display()))?;
    let mut config = BuildConfig::new(postures);
    config.entries = entries;
    config.seed = seed;
    // The built-in network, as `cargo xtask train` embeds it: the same default database.
    config.net = Some(hand_db::default_net()?);
    config.progress = true;
    let (db, report) = hand_db::build(&config).context("building the database")?;
    db.save(out)
        .with_context(|| format!("writing {}", out.display()))?;
    let peak = report.peak_rss_kib.map_or("unknown".to_string(), |k| {
        format!("{:.1} MiB", k as f64 / 1024.0)
    });
    eprintln!(
        "built {} entries in {:.1} s on {} threads (render {:.1} s, features {:.1} s, index {:.1} s CPU/wall), peak memory {peak}: {}",
        report.entries,
        report.wall.as_secs_f64(),
        report.threads,
        report.stages.render.as_secs_f64(),
        report.stages.features.as_secs_f64(),
        report.stages.index.as_secs_f64(),
        out.display()
    );
    Ok(db)
}

/// Loads the database at `path`, building the default one there first if the file is missing.
pub fn load_or_build(path: &Path, entries: usize, create_dirs: bool) -> Result<Database> {
    if path.exists() {
        return Database::load(path).with_context(|| format!("loading {}", path.display()));
    }
    eprintln!(
        "no database at {}: building the default one ({entries} entries, seed 1), once",
        path.display()
    );
    build(
        path,
        entries,
        1,
        hand_model::default_postures()?,
        create_dirs,
    )
}

fn print_info(path: &Path, db: &Database) -> Result<()> {
    let h = db.header();
    let index = db.index();
    let classes = index.bottom_class_count();
    let mut sizes: Vec<usize> = (0..classes as u32)
        .map(|c| index.members(c).len())
        .collect();
    sizes.sort_unstable();
    crate::outln!("{}", path.display())?;
    crate::outln!("  format version   {}", h.format_version)?;
    crate::outln!("  entries          {}", h.entries)?;
    let hlac_len = h.pipeline.cols * h.pipeline.rows * hlac::PATTERN_COUNT;
    let parts = match h.pipeline.thumbnail {
        Some(t) => format!("{hlac_len} HLAC + {} thumbnail", 2 * t.side * t.side),
        None => format!("{hlac_len} HLAC"),
    };
    match h.projection {
        Some(p) => crate::outln!(
            "  features/entry   {} (the pipeline's {} = {parts}, reduced to {} principal components{} fitted on {} entries)",
            h.feature_dim,
            p.from,
            p.to.saturating_sub(p.regressed),
            if p.regressed > 0 {
                format!(" + {} regressed angles", p.regressed)
            } else {
                String::new()
            },
            p.fit_rows
        ),
        None => crate::outln!("  features/entry   {} ({parts})", h.feature_dim),
    }?;
    crate::outln!("  angles/entry     {}", h.payload_dim)?;
    match db.regressor() {
        Some(r) => crate::outln!(
            "  angle regressor  {} units on the {} features (mixed into the tracker's answer)",
            r.hidden(),
            r.dim_in()
        ),
        None => crate::outln!("  angle regressor  none (the tracker answers from its neighbours)"),
    }?;
    crate::outln!("  seed             {}", h.seed)?;
    crate::outln!("  key postures     {}", h.postures.len())?;
    crate::outln!(
        "  individuals      {}",
        db.individuals()
            .iter()
            .max()
            .map_or(0, |&m| u64::from(m) + 1)
    )?;
    crate::outln!("  bottom classes   {classes}")?;
    let layers: Vec<String> = index.layer_sizes().iter().map(|n| n.to_string()).collect();
    crate::outln!("  classes/layer    {} (top first)", layers.join(" / "))?;
    if let (Some(min), Some(max)) = (sizes.first(), sizes.last()) {
        crate::outln!(
            "  class sizes      min {min}, median {}, max {max}",
            sizes[sizes.len() / 2]
        )?;
    }
    crate::outln!("  built by         {}", h.builder)?;
    Ok(())
}
