//! Runs the built-in walker with the human design: `cargo run --release --example human -- 2 thesis-code`.
use magevo_scenario::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dim = args.get(1).cloned().unwrap_or_else(|| "2".into());
    let preset = args.get(2).cloned().unwrap_or_else(|| "thesis".into());
    let sets = vec![format!("dim={dim}")];
    let s = Scenario::load(None, Some(&preset), &sets).unwrap();
    let o = s
        .simulate(&human_design(), RunLimits::default(), &mut NoObserver)
        .unwrap();
    println!(
        "dim {dim} {preset}: fitness {:.4} mm, {:?}, {} particles, {:.1} s wall, {:.2} M particle-steps/s",
        o.fitness_mm, o.termination, o.particles, o.wall_s, o.particle_steps_per_s / 1e6
    );
}
