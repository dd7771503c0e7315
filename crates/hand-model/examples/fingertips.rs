//! Prints, for every key posture (or those of a file given as the first argument), the
//! fingertip positions and the distance from the thumb tip to each fingertip: a quick way to
//! check a new posture in forward kinematics before rendering it.
//!
//! `cargo run -p hand-model --example fingertips [-- path/to/postures.toml]`

use hand_model::{Digit, HandShape, default_postures, forward_kinematics, load_postures};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let postures = match std::env::args().nth(1) {
        Some(p) => load_postures(std::path::Path::new(&p))?,
        None => default_postures()?,
    };
    let shape = HandShape::default();
    for p in &postures {
        let sk = forward_kinematics(&p.pose, &shape);
        let thumb = sk.fingertip(Digit::Thumb);
        print!("{:<12}", p.name);
        for d in Digit::ALL {
            let t = sk.fingertip(d);
            print!(" {}({:6.1},{:6.1},{:6.1})", &d.name()[..1], t.x, t.y, t.z);
        }
        print!("  thumb→");
        for d in Digit::FINGERS {
            print!(
                " {}:{:5.1}",
                &d.name()[..1],
                thumb.distance(sk.fingertip(d))
            );
        }
        println!();
    }
    Ok(())
}
