//! `copycat run --record FILE`: every frame's estimate with its timestamps, as CSV or JSON
//! Lines, written atomically (a temporary file beside the target, renamed into place when
//! the run ends, however it ends).

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use copycat_base::atomic::AtomicFile;
use estimator::FrameEstimate;

use crate::table::state_name;

/// The record's format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RecordFormat {
    /// A header row, then one row per frame.
    Csv,
    /// One JSON object per frame and line.
    JsonLines,
}

impl RecordFormat {
    /// From `--record-format`, else from the file's extension (`.jsonl`, `.json`,
    /// `.ndjson`: JSON Lines; anything else CSV).
    pub fn choose(path: &Path, given: Option<&str>) -> Result<Self> {
        match given {
            Some("csv") => Ok(Self::Csv),
            Some("jsonl" | "json" | "ndjson") => Ok(Self::JsonLines),
            Some(other) => anyhow::bail!("--record-format {other}: use csv or jsonl"),
            None => Ok(
                match path
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase)
                {
                    Some(e) if matches!(e.as_str(), "jsonl" | "json" | "ndjson") => Self::JsonLines,
                    _ => Self::Csv,
                },
            ),
        }
    }
}

/// One frame's row: which frame, when, and the estimate.
pub struct Row<'a> {
    /// The frame's number in its stream (0-based).
    pub frame: u64,
    /// Seconds since the run started, when the frame was estimated.
    pub time_s: f64,
    /// The frame's time in its source (frame / frame rate), when the source has a rate.
    pub source_time_s: Option<f64>,
    /// The estimate.
    pub estimate: &'a FrameEstimate,
}

/// Writes the record.
pub struct Recorder {
    out: AtomicFile,
    format: RecordFormat,
    line: String,
}

impl Recorder {
    /// Starts the record at `path` (its directory must exist: checked now, before the run).
    pub fn create(path: &Path, format: RecordFormat) -> Result<Self> {
        let mut out =
            AtomicFile::create(path).with_context(|| format!("creating {}", path.display()))?;
        if format == RecordFormat::Csv {
            let mut header =
                String::from("frame,time_s,source_time_s,state,distance,confidence,match_quality");
            for name in hand_model::JOINT_NAMES {
                header.push(',');
                header.push_str(name);
            }
            header.push('\n');
            out.write_all(header.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(Self {
            out,
            format,
            line: String::new(),
        })
    }

    /// Appends one frame. Angles are written in full (the shortest text that reads back as
    /// the same `f32`), so a record can be compared with another bit for bit.
    pub fn write(&mut self, row: &Row<'_>) -> Result<()> {
        use std::fmt::Write as _;
        let e = row.estimate;
        let l = &mut self.line;
        l.clear();
        match self.format {
            RecordFormat::Csv => {
                let _ = write!(l, "{},{:.6},", row.frame, row.time_s);
                if let Some(t) = row.source_time_s {
                    let _ = write!(l, "{t:.6}");
                }
                let _ = write!(
                    l,
                    ",{},{},{},{}",
                    state_name(e.state),
                    e.search.distance,
                    e.search.confidence,
                    e.match_quality
                );
                for a in e.angles {
                    let _ = write!(l, ",{a}");
                }
            }
            RecordFormat::JsonLines => {
                let num = |v: f32| {
                    if v.is_finite() {
                        v.to_string()
                    } else {
                        "null".to_string()
                    }
                };
                let _ = write!(
                    l,
                    "{{\"frame\":{},\"time_s\":{:.6},\"source_time_s\":{},\"state\":\"{}\",\
                     \"distance\":{},\"confidence\":{},\"match_quality\":{},\"angles\":{{",
                    row.frame,
                    row.time_s,
                    row.source_time_s
                        .map_or("null".to_string(), |t| format!("{t:.6}")),
                    state_name(e.state),
                    num(e.search.distance),
                    num(e.search.confidence),
                    num(e.match_quality)
                );
                for (i, (name, a)) in hand_model::JOINT_NAMES.iter().zip(e.angles).enumerate() {
                    let sep = if i == 0 { "" } else { "," };
                    let _ = write!(l, "{sep}\"{name}\":{}", num(a));
                }
                l.push_str("}}");
            }
        }
        l.push('\n');
        self.out
            .write_all(l.as_bytes())
            .with_context(|| format!("writing {}", self.out.target().display()))
    }

    /// Flushes, syncs and renames the record into place.
    pub fn finish(self) -> Result<()> {
        let target = self.out.target().to_path_buf();
        self.out
            .commit()
            .with_context(|| format!("writing {}", target.display()))
    }
}
