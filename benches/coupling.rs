//! The immersed-boundary transfers at the seed's resolution: the stencils of the 4098
//! nodes of an 8192-element capsule (R0 = 12, seed Eq. 23), spreading their forces
//! (Eq. 22), interpolating a velocity field at them from the stored stencils and on the
//! fly (Eq. 25, the latter as Heun's predictor does) and both in Heun's one pass, on
//! the 54^3 grid of the seed's fine block (4.5 R0), for each built-in kernel (the
//! seed's cosine, Eq. 24, first).
//! One thread: `RAYON_NUM_THREADS=1 cargo bench --bench coupling`.
#![allow(missing_docs)]

use capflow::core::glam::DVec3;
use capflow::core::DeltaKernel;
use capflow::core::{HeunReads, Stencils, UniformGrid};
use capflow::kernels::{cosine::Cosine, linear2::Linear2, peskin4::Peskin4, roma3::Roma3};
use capflow::membrane::Mesh;
use criterion::{criterion_group, criterion_main, Criterion};

fn transfers(c: &mut Criterion) {
    let n = 54;
    let grid = UniformGrid {
        origin: DVec3::ZERO,
        spacing: 1.0,
        dims: [n; 3],
        periodic: [false; 3],
    };
    let centre = DVec3::splat(0.5 * (n - 1) as f64 + 0.1234);
    let points: Vec<DVec3> = Mesh::capsule(5, 12.0, 10.0 / 11.0, 1.0, 0.3)
        .nodes
        .iter()
        .map(|&x| centre + x)
        .collect();
    let forces: Vec<DVec3> = points.iter().map(|&x| (x - centre) * 1e-3).collect();
    let field: Vec<[f64; 3]> = (0..n * n * n)
        .map(|s| [s as f64 * 1e-6, 1e-3, -(s as f64) * 2e-6])
        .collect();
    let kernels: [(&str, &dyn DeltaKernel); 4] = [
        ("cosine", &Cosine),
        ("peskin4", &Peskin4),
        ("roma3", &Roma3),
        ("linear2", &Linear2),
    ];
    let mut st = Stencils::default();
    let mut density = vec![[0.0; 3]; n * n * n];
    let mut out = vec![DVec3::ZERO; points.len()];
    let mut g = c.benchmark_group("transfers_r0_12");
    g.sample_size(30);
    for (name, kernel) in kernels {
        g.bench_function(format!("{name}/stencils"), |b| {
            b.iter(|| grid.stencils(kernel, &points, &mut st))
        });
        // the stencils the two benches below read, whatever the filter runs
        grid.stencils(kernel, &points, &mut st);
        g.bench_function(format!("{name}/spread"), |b| {
            b.iter(|| capflow::core::stencil::spread(&st, &forces, &mut density))
        });
        g.bench_function(format!("{name}/interpolate_stored"), |b| {
            b.iter(|| capflow::core::stencil::interpolate(&st, &field, &mut out))
        });
        g.bench_function(format!("{name}/interpolate_on_the_fly"), |b| {
            b.iter(|| grid.interpolate_at(kernel, &points, &field, &mut out))
        });
        // Heun's reads in one pass: the kept stencils' sums, the predicted points and
        // the sums at them on the fly
        let (mut predicted, mut predicted_out) = (out.clone(), out.clone());
        g.bench_function(format!("{name}/interpolate_heun"), |b| {
            b.iter(|| {
                let reads = HeunReads {
                    velocities: &mut out,
                    predicted: &mut predicted,
                    predicted_velocities: &mut predicted_out,
                };
                grid.interpolate_heun(kernel, &st, &points, 1.0, &field, reads)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, transfers);
criterion_main!(benches);
