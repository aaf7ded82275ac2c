//! Criterion micro-benchmarks of the banded DTW distance (eq. 12), the inner
//! loop of every belief update: one call per (observed agent, candidate goal).
//! Run: `cargo bench -p imarl-agent --bench dtw`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use imarl_agent::dtw::{dtw, DtwScratch};
use imarl_sim::Pos;
use std::hint::black_box;

/// An observed walk and a slightly slower prediction of it, `n` ticks each.
fn tracks(n: usize) -> (Vec<Pos>, Vec<Pos>) {
    let observed = (0..n)
        .map(|i| Pos::new(i as f32, (i as f32 * 0.3).sin()))
        .collect();
    let predicted = (0..n).map(|i| Pos::new(0.9 * i as f32, 0.0)).collect();
    (observed, predicted)
}

fn bench_dtw(c: &mut Criterion) {
    let mut group = c.benchmark_group("dtw");
    // 16 ticks is the default window; band 3 the default radius.
    for (n, band) in [(16usize, 3usize), (16, 16), (64, 3), (256, 3)] {
        let (a, b) = tracks(n);
        let mut scratch = DtwScratch::default();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(
            BenchmarkId::new(format!("band{band}"), n),
            &(a, b),
            |bench, (a, b)| bench.iter(|| dtw(black_box(a), black_box(b), band, &mut scratch)),
        );
    }
    group.finish();
}

criterion_group!(benches, bench_dtw);
criterion_main!(benches);
