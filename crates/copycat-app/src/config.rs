//! `copycat run --config FILE`: the live loop's settings in one TOML file. The command line
//! overrides the file, and the file the built-in defaults. Relative paths in the file are
//! taken from the file's directory, so a configuration can travel with its data.
//!
//! ```toml
//! [camera]
//! source = "/dev/video0"   # a device, video file, Y4M file, raw file, image directory, or "-"
//! kind = "auto"            # auto, v4l, images, y4m, raw, video
//! size = "320x240"
//! fps = 30
//! pixel_format = "yuyv"    # camera: yuyv, mjpeg, grey; raw: grey, rgb24, yuyv, i420
//! mirror = false
//!
//! [bus]
//! spec = "socketcan:can0"  # or "sim", or "log:session.log"
//! log = "session.log"      # also log the traffic (candump -L)
//!
//! [robot]
//! file = "fixtures/robot-hands/mit-22.toml"
//!
//! [database]
//! file = "target/copycat-db.bin"
//!
//! [filter]
//! smoothing = 0.5          # the tracker's smoothing: the newest frame's weight, (0, 1], 1 = none
//! enabled = true           # the robot's One Euro filter, over the robot file's [filter]
//! min_cutoff_hz = 1.5
//! beta = 0.02
//! d_cutoff_hz = 1.0
//!
//! [run]
//! realtime = false
//! frames = 1000
//! record = "angles.csv"
//! record_format = "csv"    # csv or jsonl
//! overlay = "out/"
//! quiet = false
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::Deserialize;

/// The file, as written.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Where the frames come from.
    #[serde(default)]
    pub camera: CameraSection,
    /// The CAN bus.
    #[serde(default)]
    pub bus: BusSection,
    /// The robot hand.
    #[serde(default)]
    pub robot: RobotSection,
    /// The database.
    #[serde(default)]
    pub database: DatabaseSection,
    /// Smoothing and filtering.
    #[serde(default)]
    pub filter: FilterSection,
    /// What the run does and saves.
    #[serde(default)]
    pub run: RunSection,
}

/// `[camera]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    pub source: Option<String>,
    pub kind: Option<String>,
    pub size: Option<String>,
    pub fps: Option<f64>,
    pub pixel_format: Option<String>,
    pub mirror: Option<bool>,
}

/// `[bus]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {
    pub spec: Option<String>,
    pub log: Option<PathBuf>,
}

/// `[robot]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    pub file: Option<PathBuf>,
}

/// `[database]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatabaseSection {
    pub file: Option<PathBuf>,
    /// The axial scales a hand's first frame is read at (`Estimator::set_axial_scales`).
    pub axial_scales: Option<Vec<f32>>,
}

/// `[filter]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterSection {
    pub smoothing: Option<f32>,
    pub enabled: Option<bool>,
    pub min_cutoff_hz: Option<f32>,
    pub beta: Option<f32>,
    pub d_cutoff_hz: Option<f32>,
}

/// `[run]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    pub realtime: Option<bool>,
    pub frames: Option<u64>,
    pub record: Option<PathBuf>,
    pub record_format: Option<String>,
    pub overlay: Option<PathBuf>,
    pub quiet: Option<bool>,
}

/// Largest configuration file read (a real one is a few hundred bytes).
const MAX_CONFIG_BYTES: u64 = 1 << 20;

impl RunConfig {
    /// Reads and checks `path`; an error names the file and, for a bad key or value, the
    /// key and its line.
    pub fn load(path: &Path) -> Result<Self> {
        let meta = std::fs::metadata(path)
            .with_context(|| format!("reading config file {}", path.display()))?;
        if !meta.is_file() || meta.len() > MAX_CONFIG_BYTES {
            anyhow::bail!(
                "config file {}: not a regular file of at most {MAX_CONFIG_BYTES} bytes",
                path.display()
            );
        }
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading config file {}", path.display()))?;
        let mut config: RunConfig = toml::from_str(&text).map_err(|e| {
            anyhow::anyhow!(
                "config file {}: {}",
                path.display(),
                e.to_string().trim_end()
            )
        })?;
        let base = path.parent().unwrap_or(Path::new(""));
        config.rebase(base);
        Ok(config)
    }

    /// Makes relative paths relative to `base` (the file's directory).
    fn rebase(&mut self, base: &Path) {
        let fix = |p: &mut Option<PathBuf>| {
            if let Some(path) = p {
                if path.is_relative() {
                    *path = base.join(&*path);
                }
            }
        };
        fix(&mut self.bus.log);
        fix(&mut self.robot.file);
        fix(&mut self.database.file);
        fix(&mut self.run.record);
        fix(&mut self.run.overlay);
        if let Some(s) = &mut self.camera.source {
            if s != "-" && Path::new(s).is_relative() {
                *s = base.join(&*s).display().to_string();
            }
        }
        if let Some(spec) = &mut self.bus.spec {
            if let Some(file) = spec.strip_prefix("log:") {
                if Path::new(file).is_relative() {
                    *spec = format!("log:{}", base.join(file).display());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_key_names_the_file_and_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("copycat.toml");
        std::fs::write(&path, "[camera]\nsorce = \"-\"\n").unwrap();
        let err = format!("{:#}", RunConfig::load(&path).unwrap_err());
        assert!(
            err.contains("copycat.toml") && err.contains("sorce"),
            "{err}"
        );
        std::fs::write(&path, "[camera]\nfps = \"fast\"\n").unwrap();
        let err = format!("{:#}", RunConfig::load(&path).unwrap_err());
        assert!(err.contains("copycat.toml") && err.contains("fps"), "{err}");
        std::fs::write(&path, "[camera\n").unwrap();
        let err = format!("{:#}", RunConfig::load(&path).unwrap_err());
        assert!(
            err.contains("copycat.toml") && err.contains("line 1"),
            "{err}"
        );
    }

    #[test]
    fn the_axial_scales_are_read_from_the_database_section() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, "[database]\naxial_scales = [1.0, 0.8, 1.2]\n").unwrap();
        let c = RunConfig::load(&path).unwrap();
        assert_eq!(c.database.axial_scales, Some(vec![1.0, 0.8, 1.2]));
        std::fs::write(&path, "[database]\naxial_scales = 0.8\n").unwrap();
        let err = format!("{:#}", RunConfig::load(&path).unwrap_err());
        assert!(err.contains("axial_scales"), "{err}");
    }

    #[test]
    fn relative_paths_follow_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(
            &path,
            "[camera]\nsource = \"clip.y4m\"\n[bus]\nspec = \"log:s.log\"\n[run]\nrecord = \"/abs/a.csv\"\n",
        )
        .unwrap();
        let c = RunConfig::load(&path).unwrap();
        assert_eq!(
            c.camera.source.unwrap(),
            dir.path().join("clip.y4m").display().to_string()
        );
        assert_eq!(
            c.bus.spec.unwrap(),
            format!("log:{}", dir.path().join("s.log").display())
        );
        assert_eq!(c.run.record.unwrap(), PathBuf::from("/abs/a.csv"));
    }
}
