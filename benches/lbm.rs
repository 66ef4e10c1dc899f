//! Lattice Boltzmann step of the uniform block: the matrix of `capflow bench lbm`
//! (periodic N^3 box, f64 / f32 storage, BGK / TRT), one whole step per iteration,
//! throughput in lattice-site updates; the kernels and memory patterns against each
//! other (group `lbm_kernels`: row passes, fused portable, fused AVX2, in place); and the seed's two-level lattice against the
//! uniform fine block on the seed's box (10 R0, fine block 4 R0, R0 = 8; Zou-He faces,
//! imposed shear), one fine step per iteration (`capflow bench two-level` adds the
//! errors). `cargo bench --bench lbm`.
#![allow(missing_docs)]

use capflow::bench::benchmark_block;
use capflow::lbm::{Collision, Storage};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

fn bench_one<S: Storage>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n: usize,
) {
    for (name, c) in [
        ("bgk", Collision::Bgk),
        ("trt", Collision::Trt { magic: 3.0 / 16.0 }),
    ] {
        let mut b = benchmark_block::<S>(n, c);
        b.step();
        g.bench_function(format!("{n}^3_{}_{name}", S::NAME), |bench| {
            bench.iter(|| b.step())
        });
    }
}

fn steps(c: &mut Criterion) {
    for n in [32usize, 64] {
        let mut g = c.benchmark_group("lbm_step");
        g.throughput(Throughput::Elements((n * n * n) as u64));
        g.sample_size(10);
        bench_one::<f64>(&mut g, n);
        bench_one::<f32>(&mut g, n);
        g.finish();
    }
}

fn kernels(c: &mut Criterion) {
    use capflow::bench::benchmark_state;
    use capflow::lbm::{InPlaceBlock, Sweep};
    let n = 64usize;
    let mut g = c.benchmark_group("lbm_kernels");
    g.throughput(Throughput::Elements((n * n * n) as u64));
    g.sample_size(10);
    for (name, k) in [
        ("passes", Sweep::Passes),
        ("fused", Sweep::Fused),
        ("simd", Sweep::FusedSimd),
    ] {
        let mut b = benchmark_block::<f64>(n, Collision::Bgk).with_sweep(k);
        b.step();
        g.bench_function(format!("{n}^3_f64_two_arrays_{name}"), |bench| {
            bench.iter(|| b.step())
        });
    }
    let mut b = InPlaceBlock::<f64>::new([n; 3], 0.8, Collision::Bgk);
    b.initialise(benchmark_state(n));
    b.step();
    g.throughput(Throughput::Elements(2 * (n * n * n) as u64));
    g.bench_function(format!("{n}^3_f64_in_place_simd"), |bench| {
        // two steps per iteration: the even and the odd kind
        bench.iter(|| {
            b.step();
            b.step()
        })
    });
    g.finish();
}

fn two_level(c: &mut Criterion) {
    use capflow::core::{BuildContext, FlowSpec, FluidSpec, GridSetup};
    let ctx = BuildContext {
        strain_rate: 6.3e-4,
        modulus: 1.0,
    };
    let grid = GridSetup {
        dims: [80; 3],
        tau: 1.0,
        r0_cells: 8.0,
    };
    let mut g = c.benchmark_group("seed_box_r0_8");
    g.sample_size(10);
    let specs: [(&str, Box<dyn FluidSpec>); 2] = [
        (
            "uniform_80^3",
            Box::new(capflow::lbm::UniformLbmSpec {
                collision: capflow::lbm::CollisionChoice::Trt,
                magic: 3.0 / 16.0,
                precision: capflow::lbm::Precision::F64,
                boundary: capflow::lbm::Faces::ZouHe,
                face_mass_correction: true,
            }),
        ),
        (
            "two_level_33^3_in_41^3",
            Box::new(capflow::lbm::TwoLevelLbmSpec {
                collision: capflow::lbm::CollisionChoice::Trt,
                magic: 3.0 / 16.0,
                precision: capflow::lbm::Precision::F64,
                boundary: capflow::lbm::Faces::ZouHe,
                fine_block: 4.0,
                mass_correction: true,
                face_mass_correction: true,
            }),
        ),
    ];
    for (name, spec) in specs {
        let flow = capflow::flows::PlanarFlowSpec { xi: 1.0 }
            .build(&ctx)
            .unwrap();
        let mut f = spec.build(&ctx, &grid, flow).unwrap();
        g.bench_function(format!("{name}_fine_step"), |b| {
            b.iter(|| f.step().unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, steps, kernels, two_level);
criterion_main!(benches);
