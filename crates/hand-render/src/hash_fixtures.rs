//! The frames whose hashes are kept in `fixtures/render-hashes.txt`: every key posture with
//! the default shape and the database look, a few individuals, camera-like looks and
//! photo-like looks in the photo framing.
//! `cargo xtask fixtures` writes the file; a test renders the same cases and compares.

use hand_model::{HandShape, PostureFileError, default_postures};

use crate::{Appearance, RenderConfig, Renderer};

/// One named case: what to render.
#[derive(Clone, Debug)]
pub struct HashCase {
    /// Unique case name (first column of the hash file).
    pub name: String,
    /// The render job.
    pub job: crate::RenderJob,
    /// The camera it is rendered with.
    pub config: RenderConfig,
}

/// Seed of the individuals and looks in the hash cases.
pub const HASH_SEED: u64 = 20_240_601;

/// Every case, in file order.
pub fn hash_cases() -> Result<Vec<HashCase>, PostureFileError> {
    let postures = default_postures()?;
    let mut cases = Vec::new();
    for p in &postures {
        cases.push(HashCase {
            name: format!("posture/{}", p.name),
            job: crate::RenderJob {
                pose: p.pose,
                shape: HandShape::default(),
                look: Appearance::database(),
            },
            config: RenderConfig::default(),
        });
    }
    for i in 0..3u64 {
        let shape = HandShape::sample(HASH_SEED, i);
        let p = &postures[(i as usize * 5) % postures.len()];
        cases.push(HashCase {
            name: format!("individual{i}/{}", p.name),
            job: crate::RenderJob {
                pose: shape.limits().clamp(&p.pose),
                shape,
                look: Appearance::database(),
            },
            config: RenderConfig::default(),
        });
    }
    for i in 0..2u64 {
        let p = &postures[(i as usize * 3 + 1) % postures.len()];
        cases.push(HashCase {
            name: format!("camera{i}/{}", p.name),
            job: crate::RenderJob {
                pose: p.pose,
                shape: HandShape::sample(HASH_SEED, 100 + i),
                look: Appearance::sample(HASH_SEED, i),
            },
            config: RenderConfig::default(),
        });
    }
    for i in 0..4u64 {
        let p = &postures[(i as usize * 7 + 2) % postures.len()];
        cases.push(HashCase {
            name: format!("photo{i}/{}", p.name),
            job: crate::RenderJob {
                pose: p.pose,
                shape: HandShape::sample(HASH_SEED, 200 + i),
                look: Appearance::photo_like(HASH_SEED, i),
            },
            config: RenderConfig::photo(),
        });
    }
    let p = &postures[0];
    cases.push(HashCase {
        name: format!("mirrored/{}", p.name),
        job: crate::RenderJob {
            pose: p.pose,
            shape: HandShape::default(),
            look: Appearance::database().mirrored(),
        },
        config: RenderConfig::default(),
    });
    Ok(cases)
}

/// Renders every case and formats the hash file: `name blake3-hex` per line.
pub fn render_hash_file() -> Result<String, PostureFileError> {
    let mut s = String::from(
        "# blake3 of rendered frames (grey, rgb, depth, primitive buffers): `cargo xtask fixtures`\n\
         # regenerates this file; hand-render's determinism test compares against it.\n",
    );
    for c in hash_cases()? {
        let f = Renderer::new(c.config.clone()).render(&c.job.pose, &c.job.shape, &c.job.look);
        s.push_str(&format!("{} {}\n", c.name, f.content_hash()));
    }
    Ok(s)
}

/// Parses a hash file into `(name, hex)` pairs, skipping comments and blank lines; a line
/// that is not two fields is an error naming its number.
pub fn parse_hash_file(text: &str) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line.split_whitespace();
        match (it.next(), it.next(), it.next()) {
            (Some(n), Some(h), None) => out.push((n.to_string(), h.to_string())),
            _ => return Err(format!("line {}: expected `name hash`", i + 1)),
        }
    }
    Ok(out)
}
