//! Correctness guard for performance work: steps the 2D and 3D walker blocks for 2000 steps
//! on the floor under a strong, time-varying field and prints an FNV-1a hash of the particle state
//! (x, v, C, F bit patterns) and the mean position, velocity and deformation.
//!
//! `cargo run -p magevo-mpm --release --example reference_check` — compare the mean values before
//! and after a change (they must agree to about 1e-6 relative; the hash changes whenever a float
//! sum is reordered, and is equal only for bit-identical results).
#![allow(clippy::needless_range_loop)]
use magevo_mpm::*;

#[path = "support/block.rs"]
mod block;
use block::simulation;

/// Remanence along the strip's length, flipped in the middle (a bending pattern).
fn block<const D: usize>(n_per_axis: [usize; D], lo: [f64; D], size: [f64; D]) -> ParticleSet<D> {
    block::block_with(n_per_axis, lo, size, |x| {
        let mut br = Vector::<D>::zeros();
        br[D - 2] = if x[D - 2] < lo[D - 2] + 0.5 * size[D - 2] {
            0.0778
        } else {
            -0.0778
        };
        br
    })
}

struct Fnv(u64);
impl Fnv {
    fn add(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= *b as u64;
            self.0 = self.0.wrapping_mul(0x100_0000_01b3);
        }
    }
}

fn run<const D: usize>(ps: ParticleSet<D>, steps: usize) {
    let mut sim = simulation(ps);
    for s in 0..steps {
        let t = s as f64 * 7e-7;
        let ang = 2.0 * std::f64::consts::PI * 200.0 * t;
        let mut b = Vector::<D>::zeros();
        b[D - 2] = (0.02 * ang.cos()) as Real;
        b[D - 1] = (0.02 * ang.sin()) as Real;
        sim.step(&b).unwrap();
    }
    let p = sim.particles();
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    let (mut mv, mut mf) = (vec![0.0f64; D], vec![0.0f64; D * D]);
    for i in 0..p.len() {
        for d in 0..D {
            h.add(&p.x[i][d].to_bits().to_le_bytes());
            h.add(&p.v[i][d].to_bits().to_le_bytes());
            mv[d] += p.v[i][d] as f64 / p.len() as f64;
        }
        for k in 0..D * D {
            h.add(&p.c[i][k].to_bits().to_le_bytes());
            h.add(&p.f[i][k].to_bits().to_le_bytes());
            mf[k] += p.f[i][k] as f64 / p.len() as f64;
        }
    }
    let mx = p.mean_position(|_| true).unwrap();
    println!(
        "{D}D particles {} steps {steps}: hash {:016x}",
        p.len(),
        h.0
    );
    println!("  mean x {:?}", mx.iter().collect::<Vec<_>>());
    println!("  mean v {mv:?}");
    println!("  mean F {mf:?}");
}

fn main() {
    run(
        block::<3>(
            [15, 76, 9],
            [3.0e-3, 3.8e-3, 0.15e-3],
            [1.5e-3, 3.7e-3, 0.185e-3],
        ),
        2000,
    );
    run(
        block::<2>([76, 9], [3.8e-3, 0.15e-3], [3.7e-3, 0.185e-3]),
        2000,
    );
}
