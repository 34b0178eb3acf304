//! What a searched scenario key costs per candidate: `Scenario::with_overrides`, which serializes
//! the resolved scenario to a TOML table, sets the key and parses and validates it again.
//!
//! `cargo bench -p magevo-scenario --bench overrides`. A candidate of a run with `search_keys`
//! pays this once, before its simulation (seconds), never inside the step loop.
use criterion::{criterion_group, criterion_main, Criterion};
use magevo_scenario::{overrides::set_real, Scenario};
use std::hint::black_box;
use std::time::Duration;

fn with_overrides(c: &mut Criterion) {
    let base = Scenario::builtin();
    let sets = vec![set_real("field.frequency_hz", 18.35)];
    c.bench_function("with_overrides_field_frequency", |b| {
        b.iter(|| {
            black_box(&base)
                .with_overrides(black_box(&sets), "the candidate's searched keys")
                .unwrap()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = with_overrides
}
criterion_main!(benches);
