//! The capsules that bound the arm's own links: fitted to the URDF's `<collision>` geometry for
//! the links the workcell checks, each with its over-reach, and the link pairs checked for
//! self-collision (and why the others are not). Give a workcell file to see its arm's.
//!
//! `cargo run --release --example link_capsules [-- my_cell.toml]`

use bomp::Workcell;
use bomp_robots::Robot;

/// Prints one line per capsule (link, source, radius, segment length, over-reach).
pub fn run(workcell: Option<&std::path::Path>) -> Result<Vec<String>, bomp::BompError> {
    let cell = Workcell::load_optional(workcell)?;
    let mut lines = Vec::new();
    for f in &cell.link_capsules {
        let len = (f.capsule.segment.b - f.capsule.segment.a).norm();
        lines.push(format!(
            "{:<14} {:<40} radius {:.4} m  segment {:.4} m  over-reach {:.4} m",
            f.link_name, f.source, f.capsule.radius, len, f.over_reach
        ));
    }
    if lines.is_empty() {
        lines.push("no link capsules (robot.collision_links = [] or no collision geometry)".into());
    }
    let names = cell.robot.link_names();
    for &(a, b) in &cell.self_pairs.checked {
        lines.push(format!(
            "self-collision checked: {} - {}",
            names[a], names[b]
        ));
    }
    for (&(a, b), why) in &cell.self_pairs.skipped {
        lines.push(format!(
            "self-collision skipped: {} - {} ({why:?})",
            names[a], names[b]
        ));
    }
    Ok(lines)
}

fn main() -> Result<(), bomp::BompError> {
    let arg = std::env::args().nth(1);
    for l in run(arg.as_deref().map(std::path::Path::new))? {
        println!("{l}");
    }
    Ok(())
}
