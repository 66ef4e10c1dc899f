//! The velocity demand of a capsule run (velocities stored only on the rows the
//! stencils read) through the public plugin interface: the same bits as every velocity
//! stored, for both lattice Boltzmann plugins.

use capflow_core::glam::DVec3;
use capflow_core::{
    BuildContext, FlowSpec, FluidSolver, FluidSpec, GridSetup, HeunReads, KernelSpec,
    VelocityDemand,
};
use capflow_lbm::{CollisionChoice, Faces, Precision, TwoLevelLbmSpec, UniformLbmSpec};

const RATE: f64 = 0.001;
const XI: f64 = 2.0;

/// Under the stencils' velocity demand (the steps store the velocities of the rows
/// spread on only) the coupled transfers read the same values bit for bit as with
/// every velocity stored, the step's own stencils and a predictor's (points moved
/// by a fraction of a spacing) alike; a whole-field read after such a step (the
/// Mach number, interpolation far from the stencils) recomputes the velocities from
/// the populations, equal to round-off; one step with every velocity stored gives
/// the stored reads back. For the in-place block (Zou-He faces), the two-array one
/// (periodic: rows not tracked, every row stored), f32 storage and the two-level
/// lattice.
#[test]
fn the_stencils_demand_changes_no_bit() {
    let ctx = BuildContext {
        strain_rate: RATE,
        modulus: 1.0,
    };
    let grid = GridSetup {
        dims: [24, 22, 20],
        tau: 0.8,
        r0_cells: 3.0,
    };
    let uniform = |boundary, precision| UniformLbmSpec {
        collision: CollisionChoice::Trt,
        magic: 3.0 / 16.0,
        precision,
        boundary,
        face_mass_correction: true,
    };
    let two_level = TwoLevelLbmSpec {
        collision: CollisionChoice::Trt,
        magic: 3.0 / 16.0,
        precision: Precision::F64,
        boundary: Faces::ZouHe,
        fine_block: 4.0,
        mass_correction: true,
        face_mass_correction: true,
    };
    let specs: Vec<(&str, Box<dyn FluidSpec>)> = vec![
        (
            "uniform zou-he f64",
            Box::new(uniform(Faces::ZouHe, Precision::F64)),
        ),
        (
            "uniform zou-he f32",
            Box::new(uniform(Faces::ZouHe, Precision::F32)),
        ),
        (
            "uniform periodic",
            Box::new(uniform(Faces::Periodic, Precision::F64)),
        ),
        ("two-level", Box::new(two_level)),
    ];
    let k = capflow_kernels::CosineSpec {}.build(&ctx).unwrap();
    // a ring of points around the centre, moving with the flow
    let ring: Vec<DVec3> = (0..24)
        .map(|j| {
            let a = j as f64 * std::f64::consts::TAU / 24.0;
            DVec3::new(3.0 * a.cos(), 2.5 * a.sin(), 1.5 * (2.0 * a).sin())
        })
        .collect();
    for (name, spec) in specs {
        let flow = || {
            capflow_flows::PlanarFlowSpec { xi: XI }
                .build(&ctx)
                .unwrap()
        };
        let mut a = spec.build(&ctx, &grid, flow()).unwrap();
        let mut b = spec.build(&ctx, &grid, flow()).unwrap();
        b.set_velocity_demand(VelocityDemand::Stencils);
        let mut points = ring.clone();
        let bits = |v: &[DVec3]| -> Vec<u64> {
            v.iter()
                .flat_map(|u| u.to_array().map(f64::to_bits))
                .collect()
        };
        for step in 0..30 {
            let forces: Vec<DVec3> = points
                .iter()
                .map(|p| -1e-4 * *p * (1.0 + 0.1 * step as f64))
                .collect();
            let (mut ua, mut ub) = (vec![DVec3::ZERO; 24], vec![DVec3::ZERO; 24]);
            for (s, u) in [(&mut a, &mut ua), (&mut b, &mut ub)] {
                s.couple(&*k, &points);
                s.clear_forces();
                s.spread_coupled(&forces);
                s.step().unwrap();
                s.interpolate_coupled(u);
            }
            assert_eq!(bits(&ua), bits(&ub), "{name}, step {step}: stencils");
            // Heun's reads in one call: the three steps' bits, with the predicted
            // stencils in the stored rows (dt 1) and beyond them (dt 1000: moved by
            // about three spacings, the stencils-only solver's fallback)
            for dt in [1.0, 1000.0] {
                let three = |s: &dyn FluidSolver| {
                    let mut u = vec![DVec3::ZERO; 24];
                    s.interpolate_coupled(&mut u);
                    let p: Vec<DVec3> = points.iter().zip(&u).map(|(x, u)| *x + dt * *u).collect();
                    let mut v = vec![DVec3::ZERO; 24];
                    s.interpolate(&*k, &p, &mut v);
                    [u, p, v]
                };
                let one = |s: &dyn FluidSolver| {
                    let mut r = [
                        vec![DVec3::ZERO; 24],
                        vec![DVec3::ZERO; 24],
                        vec![DVec3::ZERO; 24],
                    ];
                    let [u, p, v] = &mut r;
                    let out = HeunReads {
                        velocities: u,
                        predicted: p,
                        predicted_velocities: v,
                    };
                    s.interpolate_heun(&*k, &points, dt, out);
                    r
                };
                for (s, which) in [(&*a, "every velocity"), (&*b, "stencils")] {
                    let (want, got) = (three(s), one(s));
                    for (w, g) in want.iter().zip(&got) {
                        assert_eq!(
                            bits(g),
                            bits(w),
                            "{name}, step {step}, dt {dt}, {which}: Heun"
                        );
                    }
                }
                if dt == 1.0 {
                    assert_eq!(
                        bits(&one(&*a)[2]),
                        bits(&one(&*b)[2]),
                        "{name}, step {step}: Heun"
                    );
                }
            }
            // a predictor's positions: moved, by more than a node moves in a step,
            // across rows (within the one row stored around the stencils' rows)
            let shift = DVec3::new(0.3, 0.6, -0.6);
            let moved: Vec<DVec3> = points
                .iter()
                .zip(&ua)
                .map(|(p, u)| *p + *u + shift)
                .collect();
            let (mut pa, mut pb) = (vec![DVec3::ZERO; 24], vec![DVec3::ZERO; 24]);
            a.interpolate(&*k, &moved, &mut pa);
            b.interpolate(&*k, &moved, &mut pb);
            assert_eq!(bits(&pa), bits(&pb), "{name}, step {step}: predictor");
            for (p, u) in points.iter_mut().zip(&ua) {
                *p += *u;
            }
        }
        // the whole field after a stencils-only step: recomputed, to round-off (f32
        // storage: its vector kernel's velocities are f32 arithmetic, the
        // recomputed ones f64 from the stored populations: 1e-8 measured)
        let tol = if name.contains("f32") { 1e-6 } else { 1e-12 };
        let (ma, mb) = (a.max_mach(), b.max_mach());
        assert!((ma - mb).abs() <= tol * ma, "{name}: Mach {ma} vs {mb}");
        let far = [DVec3::new(-8.0, 7.0, -6.0)];
        let (mut fa, mut fb) = ([DVec3::ZERO], [DVec3::ZERO]);
        a.interpolate(&*k, &far, &mut fa);
        b.interpolate(&*k, &far, &mut fb);
        let scale = fa[0].length();
        assert!(
            (fa[0] - fb[0]).length() <= tol * scale,
            "{name}: far {fa:?} vs {fb:?}"
        );
        // one step with every velocity stored: the stored reads again
        b.set_velocity_demand(VelocityDemand::Everywhere);
        a.step().unwrap();
        b.step().unwrap();
        assert_eq!(a.max_mach().to_bits(), b.max_mach().to_bits(), "{name}");
        a.interpolate(&*k, &far, &mut fa);
        b.interpolate(&*k, &far, &mut fb);
        assert_eq!(bits(&fa), bits(&fb), "{name}: far after a full step");
    }
}
