//! A small capsule run: an initially spherical neo-Hookean capsule in simple shear.
#![allow(missing_docs)]

use capflow_core::glam::DVec3;
use capflow_core::{BuildContext, FlowSpec, FluidSpec, GridSetup, KernelSpec, LawSpec};
use capflow_engine::{Capsule, Simulation};
use capflow_membrane::{Mesh, Parallelism};

/// A spherical neo-Hookean capsule of radius `r0` (mesh level `level`) at the centre
/// of a 24^3 box with Zou-He faces carrying simple shear u1 = 2 s x2, TRT 3/16, tau = 1,
/// cosine kernel, membrane modulus `e` (lattice units).
fn shear_simulation(r0: f64, level: u32, s: f64, e: f64) -> Simulation {
    let tau = 1.0;
    let ctx = BuildContext {
        strain_rate: s,
        modulus: e,
    };
    let flow = capflow_flows::PlanarFlowSpec { xi: 1.0 }
        .build(&ctx)
        .unwrap();
    let fluid = capflow_lbm::UniformLbmSpec {
        collision: capflow_lbm::CollisionChoice::Trt,
        magic: 3.0 / 16.0,
        precision: capflow_lbm::Precision::F64,
        boundary: capflow_lbm::Faces::ZouHe,
        face_mass_correction: true,
    }
    .build(
        &ctx,
        &GridSetup {
            dims: [24, 24, 24],
            tau,
            r0_cells: 4.0,
        },
        flow,
    )
    .unwrap();
    let kernel = capflow_kernels::CosineSpec {}.build(&ctx).unwrap();
    let law = capflow_laws::NeoHookeanSpec {}.build(&ctx).unwrap();
    let capsule = Capsule::new(Mesh::capsule(level, r0, 1.0, 1.0, 0.0), law);
    Simulation::new(fluid, kernel, capsule)
}

/// R0 = 4 lattice spacings, box 24^3 with Zou-He faces carrying u1 = 2 s x2, tau = 1
/// (nu = 1/6), s = 1e-3 per step, capillary number mu 2s R0 / E = 0.05 (E = E_s).
/// After 1500 steps (gammadot t = 3) the capsule has stretched along the extensional
/// axis: the inclination lies between 0.35 and 0.8 rad (pi/4 at small deformation,
/// falling as it deforms; measured 0.50), D_xy rose over the first 1000 steps and
/// settled between 0.2 and 0.45 (measured 0.197, 0.286, 0.321, 0.334, 0.338, 0.338
/// every 250 steps). The published converged value at Ca = 0.05 is 0.26 to 0.28; at
/// R0 = 4 the kernel's width enlarges the effective radius (Kruger et al. 2011) and the
/// box is only 6 R0 wide, so the coarse value is higher: the band is for this set-up,
/// the convergence study belongs to the validation scenarios. The enclosed volume
/// changes by less than 1 % (measured -6.6e-4).
fn run(threads: usize, steps: u64) -> (Vec<f64>, Vec<DVec3>, f64, f64) {
    let (r0, s, tau, ca) = (4.0, 1e-3, 1.0, 0.05);
    let mu = (tau - 0.5) / 3.0;
    let mut sim = shear_simulation(r0, 4, s, mu * 2.0 * s * r0 / ca);
    sim.parallelism = Parallelism::Rayon;
    let pool = capflow_core_pool(threads);
    let v0 = sim.capsule.measures().volume;
    let mut d = Vec::new();
    pool.install(|| {
        for k in 0..steps {
            sim.step().unwrap();
            if (k + 1) % 250 == 0 {
                d.push(sim.capsule.measures().d_xy);
            }
        }
    });
    let m = sim.capsule.measures();
    (
        d,
        sim.capsule.positions.clone(),
        m.theta,
        m.volume / v0 - 1.0,
    )
}

fn capflow_core_pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn capsule_deforms_along_the_extensional_axis_and_keeps_its_volume() {
    let (d, _, theta, dv) = run(2, 1500);
    eprintln!("D_xy every 250 steps: {d:?}; theta {theta}; volume change {dv:e}");
    assert!(
        d[..4].windows(2).all(|w| w[1] > w[0]),
        "D_xy grows at first: {d:?}"
    );
    assert!((0.2..0.45).contains(d.last().unwrap()), "D_xy {d:?}");
    assert!((0.35..0.8).contains(&theta), "inclination {theta}");
    assert!(dv.abs() < 0.01, "volume change {dv}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (_, a, _, _) = run(1, 60);
    let (_, b, _, _) = run(2, 60);
    assert!(a == b, "1 and 2 threads give identical node positions");
}

/// Steps until a capsule at membrane number E dt / (mu dx) = `number` goes unstable
/// (None if it survives `steps`), with the cosine kernel: R0 = 4, 24^3, tau = 1,
/// 2s = 2.08e-3 per step, the 512-element mesh.
fn unstable_after(number: f64, steps: u64) -> Option<u64> {
    let mu = (1.0 - 0.5) / 3.0;
    let mut sim = shear_simulation(4.0, 3, 1.0416666666666667e-3, number * mu);
    for _ in 0..steps {
        if sim.step().is_err() {
            return Some(sim.steps);
        }
    }
    None
}

/// The cosine kernel's documented membrane-number limit (20, KernelProperties) is
/// safe, and the explicit coupling really does fail not far above it: at 20 the
/// capsule survives 400 steps, at 83 (measured onset between 42 and 83, docs/capsule.md)
/// it leaves the grid within 200 steps. If the coupling changes so that the limit no
/// longer brackets the onset, this fails and the documented limit must be re-measured.
#[test]
fn the_membrane_number_limit_brackets_the_explicit_instability() {
    let limit = capflow_kernels::CosineSpec {}
        .build(&BuildContext::default())
        .unwrap()
        .properties()
        .membrane_number_limit;
    assert_eq!(limit, 20.0);
    assert_eq!(unstable_after(limit, 400), None, "stable at the limit");
    let blow = unstable_after(83.3, 200);
    assert!(blow.is_some(), "unstable at 83");
}
