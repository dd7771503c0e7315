//! Import of joint limits and mimic joints from a URDF file.
//!
//! Only `<joint>` elements are read: `name`, `type`, `<limit lower upper velocity effort>`
//! and `<mimic joint multiplier offset>`. URDF angles are radians; the robot-hand description
//! works in degrees, the conversion happens in [`crate::RobotHand::apply_urdf`].

use std::path::{Path, PathBuf};

use crate::error::ConfigError;

/// `<limit>` of a URDF joint (radians, rad/s, N·m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UrdfLimit {
    /// Lower position limit, rad.
    pub lower: f64,
    /// Upper position limit, rad.
    pub upper: f64,
    /// Velocity limit, rad/s (0 when absent).
    pub velocity: f64,
    /// Effort limit, N·m (0 when absent).
    pub effort: f64,
}

/// `<mimic>` of a URDF joint: `value = multiplier × joint + offset`.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfMimic {
    /// The joint followed.
    pub joint: String,
    /// Multiplier (default 1).
    pub multiplier: f64,
    /// Offset, rad (default 0).
    pub offset: f64,
}

/// One URDF joint.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfJoint {
    /// Joint name.
    pub name: String,
    /// `revolute`, `continuous`, `prismatic`, `fixed`, …
    pub kind: String,
    /// Limits, if given.
    pub limit: Option<UrdfLimit>,
    /// Mimic relation, if any.
    pub mimic: Option<UrdfMimic>,
    /// Line of the `<joint>` element in the file.
    pub line: usize,
}

/// The joints of a URDF file.
#[derive(Clone, Debug, PartialEq)]
pub struct Urdf {
    /// Robot name.
    pub robot: String,
    /// Joints, in file order.
    pub joints: Vec<UrdfJoint>,
    /// The file read (for error messages).
    pub path: PathBuf,
}

impl Urdf {
    /// Reads a URDF file: a regular file of at most `copycat_base::files::MAX_URDF_FILE`
    /// bytes (a device or FIFO is refused before anything is read).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = copycat_base::read_to_string_bounded(path, copycat_base::files::MAX_URDF_FILE)
            .map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses URDF text; `path` is used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let bad = |line: usize, column: usize, field: &str, message: String| ConfigError::Invalid {
            path: path.to_path_buf(),
            line,
            column,
            field: field.to_string(),
            message,
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| {
            let p = e.pos();
            bad(p.row as usize, p.col as usize, "xml", e.to_string())
        })?;
        let root = doc.root_element();
        if root.tag_name().name() != "robot" {
            let p = doc.text_pos_at(root.range().start);
            return Err(bad(
                p.row as usize,
                p.col as usize,
                "robot",
                format!(
                    "root element is <{}>, expected <robot>",
                    root.tag_name().name()
                ),
            ));
        }
        let pos = |n: roxmltree::Node| {
            let p = doc.text_pos_at(n.range().start);
            (p.row as usize, p.col as usize)
        };
        let num =
            |n: roxmltree::Node, attr: &str, default: Option<f64>| -> Result<f64, ConfigError> {
                match n.attribute(attr) {
                    Some(v) => v
                        .trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| {
                            let (l, c) = pos(n);
                            bad(
                                l,
                                c,
                                attr,
                                format!(
                                    "<{}> attribute `{attr}`: `{v}` is not a finite number",
                                    n.tag_name().name()
                                ),
                            )
                        }),
                    None => default.ok_or_else(|| {
                        let (l, c) = pos(n);
                        bad(
                            l,
                            c,
                            attr,
                            format!("<{}> is missing attribute `{attr}`", n.tag_name().name()),
                        )
                    }),
                }
            };
        let mut joints = Vec::new();
        for j in root.children().filter(|n| n.has_tag_name("joint")) {
            let (line, col) = pos(j);
            let name = j
                .attribute("name")
                .ok_or_else(|| bad(line, col, "name", "<joint> has no name".into()))?
                .to_string();
            let kind = j.attribute("type").unwrap_or("fixed").to_string();
            let mut limit = None;
            let mut mimic = None;
            for c in j.children().filter(|n| n.is_element()) {
                match c.tag_name().name() {
                    "limit" => {
                        limit = Some(UrdfLimit {
                            lower: num(c, "lower", Some(0.0))?,
                            upper: num(c, "upper", Some(0.0))?,
                            velocity: num(c, "velocity", Some(0.0))?,
                            effort: num(c, "effort", Some(0.0))?,
                        });
                    }
                    "mimic" => {
                        let (l, cc) = pos(c);
                        let joint = c.attribute("joint").ok_or_else(|| {
                            bad(l, cc, "joint", "<mimic> has no `joint` attribute".into())
                        })?;
                        mimic = Some(UrdfMimic {
                            joint: joint.to_string(),
                            multiplier: num(c, "multiplier", Some(1.0))?,
                            offset: num(c, "offset", Some(0.0))?,
                        });
                    }
                    _ => {}
                }
            }
            if kind == "revolute" && limit.is_none() {
                return Err(bad(
                    line,
                    col,
                    "limit",
                    format!("revolute joint `{name}` has no <limit>"),
                ));
            }
            joints.push(UrdfJoint {
                name,
                kind,
                limit,
                mimic,
                line,
            });
        }
        Ok(Urdf {
            robot: root.attribute("name").unwrap_or("").to_string(),
            joints,
            path: path.to_path_buf(),
        })
    }
}
