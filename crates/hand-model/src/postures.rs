//! Key postures: named poses kept in a TOML file that users extend without recompiling.
//!
//! ```toml
//! [[posture]]
//! name = "pointing"
//! thumb_rotation = 50     # any joint of JOINT_NAMES, degrees; omitted joints are 0
//! index_mcp = 0
//! middle_mcp = 85
//! ```
//!
//! Unknown joint names, repeated posture names, non-numeric, NaN/infinite or out-of-range
//! angles (against [`JointLimits::default`]) are errors naming the file and line.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::joint::{JOINT_COUNT, Joint};
use crate::limits::JointLimits;
use crate::pose::{HandPose, PoseError};

/// The project's key postures (`fixtures/postures.toml`), compiled in.
pub const DEFAULT_POSTURES_TOML: &str = include_str!("../../../fixtures/postures.toml");

/// Origin name used for [`DEFAULT_POSTURES_TOML`] in error messages.
pub const DEFAULT_POSTURES_ORIGIN: &str = "fixtures/postures.toml";

/// A named pose.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyPosture {
    /// The posture's name, unique within its file.
    pub name: String,
    /// Its joint angles.
    pub pose: HandPose,
}

/// A posture file could not be read or understood.
#[derive(Debug, thiserror::Error)]
pub enum PostureFileError {
    /// The file could not be read.
    #[error("{path}: cannot read posture file: {source}")]
    Io {
        /// The file.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid, at a known line.
    #[error("{origin}:{line}: {message}")]
    Invalid {
        /// The file (or other origin) name.
        origin: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

impl PostureFileError {
    /// The 1-based line of the problem, if it is a content error.
    pub fn line(&self) -> Option<usize> {
        match self {
            PostureFileError::Io { .. } => None,
            PostureFileError::Invalid { line, .. } => Some(*line),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRepr {
    #[serde(default)]
    posture: Vec<Spanned<BTreeMap<Spanned<String>, Spanned<toml::Value>>>>,
}

/// Reads and validates a posture file; errors name the file and line.
pub fn load_postures(path: &Path) -> Result<Vec<KeyPosture>, PostureFileError> {
    // A regular file of bounded size: a device or FIFO is refused before anything is read.
    let text = copycat_base::read_to_string_bounded(path, copycat_base::files::MAX_CONFIG_FILE)
        .map_err(|source| PostureFileError::Io {
            path: path.display().to_string(),
            source,
        })?;
    parse_postures(&text, &path.display().to_string())
}

/// The compiled-in key postures of `fixtures/postures.toml`.
pub fn default_postures() -> Result<Vec<KeyPosture>, PostureFileError> {
    parse_postures(DEFAULT_POSTURES_TOML, DEFAULT_POSTURES_ORIGIN)
}

/// Parses posture TOML text; `origin` (a file name) is used in error messages.
pub fn parse_postures(text: &str, origin: &str) -> Result<Vec<KeyPosture>, PostureFileError> {
    let line_of = |offset: usize| line_at(text, offset);
    let invalid = |offset: usize, message: String| PostureFileError::Invalid {
        origin: origin.to_string(),
        line: line_of(offset),
        message,
    };
    let file: FileRepr = toml::from_str(text).map_err(|e| {
        let offset = e.span().map(|s| s.start).unwrap_or(0);
        invalid(offset, e.message().to_string())
    })?;
    let limits = JointLimits::default();
    let mut out: Vec<KeyPosture> = Vec::with_capacity(file.posture.len());
    let mut names: BTreeMap<String, usize> = BTreeMap::new();
    for table in &file.posture {
        let table_start = table.span().start;
        let mut name: Option<String> = None;
        let mut angles = [0.0f32; JOINT_COUNT];
        for (key, value) in table.get_ref() {
            let at = value.span().start;
            if key.get_ref() == "name" {
                match value.get_ref() {
                    toml::Value::String(s) if !s.trim().is_empty() => {
                        if let Some(first) = names.get(s) {
                            return Err(invalid(
                                at,
                                format!("posture `{s}` is defined twice (first at line {first})"),
                            ));
                        }
                        names.insert(s.clone(), line_of(at));
                        name = Some(s.clone());
                    }
                    _ => return Err(invalid(at, "`name` must be a non-empty string".into())),
                }
                continue;
            }
            let joint = Joint::from_name(key.get_ref()).ok_or_else(|| {
                invalid(
                    key.span().start,
                    format!(
                        "unknown joint `{}` (expected `name` or one of: {})",
                        key.get_ref(),
                        crate::JOINT_NAMES.join(", ")
                    ),
                )
            })?;
            let deg = match value.get_ref() {
                toml::Value::Integer(i) => *i as f32,
                toml::Value::Float(f) => *f as f32,
                other => {
                    return Err(invalid(
                        at,
                        format!(
                            "joint `{joint}`: expected an angle in degrees, found a {}",
                            other.type_str()
                        ),
                    ));
                }
            };
            limits
                .check_angle(joint, deg)
                .map_err(|e: PoseError| invalid(at, e.to_string()))?;
            angles[joint.index()] = deg;
        }
        let name = name.ok_or_else(|| invalid(table_start, "posture has no `name`".into()))?;
        let pose =
            HandPose::from_degrees(angles).map_err(|e| invalid(table_start, e.to_string()))?;
        out.push(KeyPosture { name, pose });
    }
    if out.is_empty() {
        return Err(invalid(0, "no `[[posture]]` tables found".into()));
    }
    Ok(out)
}

/// The posture with this name, if present.
pub fn find_posture<'a>(postures: &'a [KeyPosture], name: &str) -> Option<&'a KeyPosture> {
    postures.iter().find(|p| p.name == name)
}

/// 1-based line number of a byte offset.
fn line_at(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    1 + text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}
