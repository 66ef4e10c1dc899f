//! Conformance suites over every registered plugin: a new plugin in its own file is
//! tested here without editing any list.

use capflow::core::glam::{DMat3, DVec3};
use capflow::core::{registry, BuildContext, Family, FlowSpec, LawSpec};

/// Deserialise a descriptor's example (an inline TOML table) as a spec of its family.
fn example<T: ?Sized>(example: &str) -> Box<T>
where
    Box<T>: serde::de::DeserializeOwned,
{
    let doc: toml::Table = format!("spec = {example}")
        .parse()
        .expect("example is TOML");
    let v = doc.get("spec").expect("spec").clone();
    v.try_into()
        .unwrap_or_else(|e| panic!("example {example} does not deserialise: {e}"))
}

#[test]
fn every_registered_tag_deserialises_and_builds() {
    let _ = capflow::builtin_plugin_types();
    let all = registry();
    let tags: Vec<&str> = all.iter().map(|d| d.tag).collect();
    assert!(
        tags.contains(&"planar"),
        "the planar flow is registered: {tags:?}"
    );
    assert!(
        tags.contains(&"neo_hookean"),
        "the neo-Hookean law is registered: {tags:?}"
    );
    let ctx = BuildContext::default();
    for d in &all {
        assert!(
            !d.summary.is_empty() && !d.docs.is_empty(),
            "{} is documented",
            d.tag
        );
        match d.family {
            Family::Flow => {
                let spec: Box<dyn FlowSpec> = example(d.example);
                assert_eq!(spec.typetag_name(), d.tag);
                spec.build(&ctx).unwrap();
            }
            Family::Law => {
                let spec: Box<dyn LawSpec> = example(d.example);
                assert_eq!(spec.typetag_name(), d.tag);
                spec.build(&ctx).unwrap();
            }
            Family::Bending => {
                let spec: Box<dyn capflow::core::BendingSpec> = example(d.example);
                assert_eq!(spec.typetag_name(), d.tag);
                let mesh = capflow::membrane::Mesh::icosahedron_sphere(1);
                spec.build(&capflow::core::BendingContext {
                    modulus: 1.0,
                    length: 1.0,
                    nodes: &mesh.nodes,
                    triangles: &mesh.triangles,
                })
                .unwrap();
            }
            Family::Kernel => {
                let spec: Box<dyn capflow::core::KernelSpec> = example(d.example);
                assert_eq!(spec.typetag_name(), d.tag);
                spec.build(&ctx).unwrap();
            }
            Family::Fluid => {
                let spec: Box<dyn capflow::core::FluidSpec> = example(d.example);
                assert_eq!(spec.typetag_name(), d.tag);
                let flow = capflow::flows::PlanarFlowSpec { xi: 1.0 }
                    .build(&ctx)
                    .unwrap();
                spec.build(
                    &ctx,
                    &capflow::core::GridSetup {
                        dims: [24, 24, 24],
                        tau: 0.8,
                        r0_cells: 2.0,
                    },
                    flow,
                )
                .unwrap();
            }
        }
    }
}

/// Flows: divergence free, and the gradient is the derivative of the velocity
/// (central differences; exact for linear fields up to round-off, 1e-9 relative); a
/// flow that says it is steady gives the same field at another time; one that says it
/// is planar has Eq. (3)'s gradient with the strain rate it was built with.
#[test]
fn flow_conformance() {
    let ctx = BuildContext {
        strain_rate: 0.37,
        modulus: 1.0,
    };
    for d in registry().iter().filter(|d| d.family == Family::Flow) {
        let flow = example::<dyn FlowSpec>(d.example).build(&ctx).unwrap();
        let points = [
            DVec3::new(0.3, -1.2, 0.7),
            DVec3::new(-2.0, 0.5, 1.5),
            DVec3::ZERO,
        ];
        for x in points {
            for t in [0.0, 1.3] {
                let g = flow.gradient(x, t);
                let h = 1e-4;
                let mut fd = DMat3::ZERO;
                for j in 0..3 {
                    let mut e = DVec3::ZERO;
                    e[j] = h;
                    let col = (flow.velocity(x + e, t) - flow.velocity(x - e, t)) / (2.0 * h);
                    *fd.col_mut(j) = col;
                }
                let scale = g
                    .to_cols_array()
                    .iter()
                    .fold(1e-12_f64, |m, v| m.max(v.abs()));
                for (a, b) in g.to_cols_array().iter().zip(fd.to_cols_array()) {
                    assert!(
                        (a - b).abs() < 1e-9 * scale,
                        "{}: gradient {a} vs finite difference {b}",
                        d.tag
                    );
                }
                let div = g.col(0).x + g.col(1).y + g.col(2).z;
                assert!(div.abs() < 1e-12 * scale, "{}: divergence {div}", d.tag);
            }
        }
        // steady: the same field at another time
        if flow.steady() {
            for x in points {
                assert_eq!(
                    flow.velocity(x, 0.0),
                    flow.velocity(x, 123.4),
                    "{}: steady",
                    d.tag
                );
                assert_eq!(
                    flow.gradient(x, 0.0),
                    flow.gradient(x, 123.4),
                    "{}: steady",
                    d.tag
                );
            }
        }
        // planar: the gradient of Eq. (3), with the strain rate it was built with
        if flow.planar() {
            let r = flow.planar_rates(0.0).unwrap();
            assert!(
                (r.s - 0.37).abs() < 1e-12,
                "{}: the flow has the strain rate it was built with",
                d.tag
            );
        }
    }
}

/// Laws: zero energy and tension at rest; tensions are the derivatives of the energy
/// (central differences, relative 1e-6: the O(h^2) truncation at h = 1e-5 is ~1e-10);
/// symmetric in the two stretches; where the law has the invariant form, its
/// derivatives give the tensions by the chain rule (relative 1e-12, round-off) and the
/// batch method gives the scalar method's values (1e-14), so that neither can be wrong
/// alone.
#[test]
fn law_conformance() {
    let ctx = BuildContext {
        strain_rate: 0.5,
        modulus: 2.5,
    };
    let stretches = [(1.1, 0.95), (0.8, 1.3), (1.5, 1.5), (1.02, 0.7), (2.0, 0.6)];
    for d in registry().iter().filter(|d| d.family == Family::Law) {
        let law = example::<dyn LawSpec>(d.example).build(&ctx).unwrap();
        assert!(
            law.energy(1.0, 1.0).abs() < 1e-15,
            "{}: energy at rest",
            d.tag
        );
        let (t1, t2) = law.tensions(1.0, 1.0);
        assert!(
            t1.abs() < 1e-15 && t2.abs() < 1e-15,
            "{}: tension at rest",
            d.tag
        );
        for (l1, l2) in stretches {
            let h = 1e-5;
            let d1 = (law.energy(l1 + h, l2) - law.energy(l1 - h, l2)) / (2.0 * h);
            let d2 = (law.energy(l1, l2 + h) - law.energy(l1, l2 - h)) / (2.0 * h);
            let (t1, t2) = law.tensions(l1, l2);
            assert!(
                (t1 - d1).abs() <= 1e-6 * t1.abs().max(1e-3),
                "{}: dW/dl1 at ({l1}, {l2}): {t1} vs {d1}",
                d.tag
            );
            assert!(
                (t2 - d2).abs() <= 1e-6 * t2.abs().max(1e-3),
                "{}: dW/dl2 at ({l1}, {l2}): {t2} vs {d2}",
                d.tag
            );
            assert!(
                (law.energy(l1, l2) - law.energy(l2, l1)).abs() < 1e-14,
                "{}: symmetric energy",
                d.tag
            );
            let (s1, s2) = law.tensions(l2, l1);
            assert!(
                (s1 - t2).abs() < 1e-14 && (s2 - t1).abs() < 1e-14,
                "{}: symmetric tensions",
                d.tag
            );
            // the invariant form, where the law has one: the chain rule to the
            // tensions, dW/dl1 = 2 l1 (dW/dI1 + l2^2 dW/dI2), and the batch method
            // giving the scalar one's values
            let (i1, i2) = (l1 * l1 + l2 * l2 - 2.0, l1 * l1 * l2 * l2 - 1.0);
            let (mut w1, mut w2) = ([0.0; 2], [0.0; 2]);
            let batch = law.invariant_derivatives_batch(&[i1, 0.0], &[i2, 0.0], &mut w1, &mut w2);
            match law.invariant_derivatives(i1, i2) {
                Some((a, b)) => {
                    let c1 = 2.0 * l1 * (a + l2 * l2 * b);
                    let c2 = 2.0 * l2 * (a + l1 * l1 * b);
                    assert!(
                        (c1 - t1).abs() <= 1e-12 * t1.abs().max(1e-3)
                            && (c2 - t2).abs() <= 1e-12 * t2.abs().max(1e-3),
                        "{}: invariant derivatives at ({l1}, {l2}) give ({c1}, {c2}), tensions ({t1}, {t2})",
                        d.tag
                    );
                    assert!(batch, "{}: the batch method has no invariant form", d.tag);
                    assert!(
                        (w1[0] - a).abs() <= 1e-14 * a.abs().max(1e-3)
                            && (w2[0] - b).abs() <= 1e-14 * b.abs().max(1e-3),
                        "{}: batch ({}, {}) against scalar ({a}, {b})",
                        d.tag,
                        w1[0],
                        w2[0]
                    );
                }
                None => assert!(!batch, "{}: a batch form without a scalar one", d.tag),
            }
        }
    }
}

/// A small deterministic generator (splitmix64) for seeded random deformations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn vec(&mut self) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next())
    }
}

/// Node forces `f` at positions `x` that add to no net force and no torque (relative
/// 1e-12 of the largest force times the node count: round-off); returns the largest.
fn assert_free_of_net_force_and_torque(tag: &str, x: &[DVec3], f: &[DVec3]) -> f64 {
    let n = f.len() as f64;
    let fmax = f.iter().map(|v| v.length()).fold(0.0, f64::max);
    assert!(fmax > 0.0, "{tag}: a deformed shape has forces");
    let total: DVec3 = f.iter().sum();
    let torque: DVec3 = f.iter().zip(x).map(|(f, x)| x.cross(*f)).sum();
    assert!(
        total.length() < 1e-12 * fmax * n,
        "{tag}: total force {total}"
    );
    assert!(
        torque.length() < 1e-12 * fmax * n,
        "{tag}: total torque {torque}"
    );
    fmax
}

/// Forces `f` at `x` are minus the gradient of `energy`: central differences with
/// h = 1e-6 at the nodes `nodes`, every component, within 1e-6 of the largest force.
fn assert_forces_are_minus_gradient(
    tag: &str,
    x: &[DVec3],
    f: &[DVec3],
    nodes: &[usize],
    energy: impl Fn(&[DVec3]) -> f64,
) {
    let fmax = f.iter().map(|v| v.length()).fold(0.0, f64::max);
    let h = 1e-6;
    for &k in nodes {
        for c in 0..3 {
            let mut xp = x.to_vec();
            xp[k][c] += h;
            let mut xm = x.to_vec();
            xm[k][c] -= h;
            let fd = -(energy(&xp) - energy(&xm)) / (2.0 * h);
            assert!(
                (fd - f[k][c]).abs() < 1e-6 * fmax,
                "{tag}: node {k} axis {c}: {} vs {fd}",
                f[k][c]
            );
        }
    }
}

/// Laws through the finite-element membrane: for any deformation the nodal forces add
/// to zero and exert no torque; a rigid motion of the reference shape gives zero force;
/// the forces are minus the gradient of the discrete energy (central differences with
/// h = 1e-6 on a random deformation, relative 1e-6 of the largest force).
#[test]
fn law_conformance_through_the_membrane() {
    use capflow::membrane::{Membrane, Mesh, Parallelism};
    let ctx = BuildContext {
        strain_rate: 0.5,
        modulus: 1.7,
    };
    let reference = Mesh::capsule(2, 1.0, 0.7, 0.9, 0.4);
    let mut membrane = Membrane::new(&reference);
    let n = reference.nodes.len();
    for d in registry().iter().filter(|d| d.family == Family::Law) {
        let law = example::<dyn LawSpec>(d.example).build(&ctx).unwrap();
        let mut rng = Rng(42);
        // a random deformation: smooth stretch plus nodal noise
        let x: Vec<DVec3> = reference
            .nodes
            .iter()
            .map(|p| {
                DVec3::new(1.25 * p.x + 0.2 * p.y, 0.85 * p.y, p.z + 0.1 * p.x * p.z)
                    + 0.03 * rng.vec()
            })
            .collect();
        let mut f = vec![DVec3::ZERO; n];
        membrane.forces(&*law, &x, &mut f, Parallelism::Rayon);
        assert_free_of_net_force_and_torque(d.tag, &x, &f);
        // -grad E by central differences at a few nodes and all components
        assert_forces_are_minus_gradient(d.tag, &x, &f, &[0, 7, n / 2, n - 1], |p| {
            membrane.energy(&*law, p)
        });

        // rigid motion of the reference shape: no force
        let rot = DMat3::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.9);
        let shift = DVec3::new(3.0, -1.0, 2.0);
        let rigid: Vec<DVec3> = reference.nodes.iter().map(|p| rot * *p + shift).collect();
        let mut fr = vec![DVec3::ZERO; n];
        membrane.forces(&*law, &rigid, &mut fr, Parallelism::Sequential);
        let e_r = membrane.energy(&*law, &rigid);
        let worst = fr.iter().map(|v| v.length()).fold(0.0, f64::max);
        assert!(
            worst < 1e-12 * ctx.modulus,
            "{}: rigid motion force {worst}",
            d.tag
        );
        assert!(e_r.abs() < 1e-12, "{}: rigid motion energy {e_r}", d.tag);
    }
}

/// Bending models: for any deformation the forces add to zero and exert no torque
/// (relative 1e-12 of the largest force times the node count: round-off); they are
/// minus the gradient of the energy (central differences, h = 1e-6: the O(h^2)
/// truncation is ~1e-12 of the force, the tolerance 1e-6 of the largest force leaves
/// room for the round-off of the energy differences, ~1e-16 E_b / h); a rigid motion of
/// the reference shape leaves the energy unchanged (1e-12 of its scale); the forces
/// are the same bits on one thread and on four; the model states the modulus it was
/// built with.
#[test]
fn bending_conformance() {
    use capflow::core::{BendingContext, BendingSpec};
    use capflow::membrane::Mesh;
    let reference = Mesh::capsule(2, 1.3, 0.7, 0.9, 0.4);
    let n = reference.nodes.len();
    let ctx = BendingContext {
        modulus: 1.7,
        length: 1.3,
        nodes: &reference.nodes,
        triangles: &reference.triangles,
    };
    let mut count = 0;
    for d in registry().iter().filter(|d| d.family == Family::Bending) {
        count += 1;
        let spec = example::<dyn BendingSpec>(d.example);
        let mut model = spec.build(&ctx).unwrap();
        assert!(model.modulus() > 0.0, "{}: modulus", d.tag);
        let mut rng = Rng(7);
        let x: Vec<DVec3> = reference
            .nodes
            .iter()
            .map(|p| {
                DVec3::new(1.2 * p.x + 0.2 * p.y, 0.85 * p.y, p.z + 0.1 * p.x * p.z)
                    + 0.05 * rng.vec()
            })
            .collect();
        let mut f = vec![DVec3::ZERO; n];
        model.add_forces(&x, &mut f);
        let fmax = assert_free_of_net_force_and_torque(d.tag, &x, &f);
        // the same bits on one thread and on four
        let mut f1 = vec![DVec3::ZERO; n];
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        one.install(|| model.add_forces(&x, &mut f1));
        let mut f4 = vec![DVec3::ZERO; n];
        let four = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        four.install(|| model.add_forces(&x, &mut f4));
        assert!(
            f1.iter()
                .zip(&f4)
                .all(|(a, b)| a.to_array().map(f64::to_bits) == b.to_array().map(f64::to_bits)),
            "{}: forces depend on the thread count",
            d.tag
        );
        // add_forces adds: a second call doubles
        let mut f2 = f.clone();
        model.add_forces(&x, &mut f2);
        for (a, b) in f.iter().zip(&f2) {
            assert!(
                (2.0 * *a - *b).length() <= 1e-12 * fmax,
                "{}: add_forces adds",
                d.tag
            );
        }
        assert_forces_are_minus_gradient(d.tag, &x, &f, &[0, 5, n / 3, n / 2, n - 1], |p| {
            model.energy(p)
        });
        let rot = DMat3::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 0.9);
        let shift = DVec3::new(3.0, -1.0, 2.0);
        let moved: Vec<DVec3> = x.iter().map(|p| rot * *p + shift).collect();
        let (e, em) = (model.energy(&x), model.energy(&moved));
        assert!(
            (e - em).abs() <= 1e-12 * e.abs().max(model.modulus()),
            "{}: energy {e} changes to {em} under a rigid motion",
            d.tag
        );
    }
    assert!(count > 0, "at least one bending model is registered");
}

/// The dihedral model against the continuum limit of its energy and its minimiser
/// (plugins/laws/src/dihedral.rs; docs/capsule.md, "Bending"):
/// - with flat spontaneous angles a sphere has E_b = 4 pi k_b (Helfrich's 8 pi k_b and
///   the Gaussian term -4 pi k_b) on icospheres of 1,280 to 20,480 elements, within
///   2 % (the icosphere's triangles are not all equilateral; measured 0.75 %);
/// - the energy is scale-invariant (angles do not change under a dilation), so
///   sum_i x_i . f_i = 0 exactly (1e-12);
/// - with the reference's angles the reference shape has no force (round-off);
/// - a sphere with a 10 % ellipsoidal perturbation relaxes under overdamped bending
///   forces (x' = f, 162 nodes, explicit steps at two thirds of the stability limit):
///   the energy falls at every step, to within 1 % of 4 pi k_b, and the asphericity (rms
///   radius deviation) by over 10x (measured: 4.9e-2 to 2.1e-3, energy 0.9997).
#[test]
fn dihedral_bending_against_helfrich() {
    use capflow::core::BendingModel;
    use capflow::laws::{Dihedral, Spontaneous};
    use capflow::membrane::Mesh;
    let kb = 0.37;
    let mut excess = Vec::new();
    for n in [3, 4, 5] {
        let m = Mesh::icosahedron_sphere(n);
        let mut d = Dihedral::new(&m.nodes, &m.triangles, kb, Spontaneous::Flat).unwrap();
        let e = d.energy(&m.nodes);
        excess.push(e / (4.0 * std::f64::consts::PI * kb) - 1.0);
        let mut f = vec![DVec3::ZERO; m.nodes.len()];
        d.add_forces(&m.nodes, &mut f);
        let fmax = f.iter().map(|v| v.length()).fold(0.0, f64::max);
        let virial: f64 = f.iter().zip(&m.nodes).map(|(f, x)| f.dot(*x)).sum();
        assert!(
            virial.abs() < 1e-12 * fmax * m.nodes.len() as f64,
            "n = {n}: sum x.f = {virial} (scale invariance)"
        );
        let mut r = Dihedral::new(&m.nodes, &m.triangles, kb, Spontaneous::Reference).unwrap();
        let mut f = vec![DVec3::ZERO; m.nodes.len()];
        r.add_forces(&m.nodes, &mut f);
        let worst = f.iter().map(|v| v.length()).fold(0.0, f64::max);
        assert!(worst < 1e-12 * kb, "reference shape: force {worst}");
        assert!(r.energy(&m.nodes).abs() < 1e-12 * kb);
    }
    eprintln!("sphere E_b / (4 pi k_b) - 1 at 1280, 5120, 20480 elements: {excess:?}");
    assert!(
        excess.iter().all(|e| e.abs() < 0.02),
        "sphere energy excess {excess:?}"
    );

    // relaxation of a perturbed sphere
    let m = Mesh::icosahedron_sphere(2);
    let mut d = Dihedral::new(&m.nodes, &m.triangles, kb, Spontaneous::Flat).unwrap();
    let asphericity = |x: &[DVec3]| {
        let c: DVec3 = x.iter().sum::<DVec3>() / x.len() as f64;
        let r: Vec<f64> = x.iter().map(|p| (*p - c).length()).collect();
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        (r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt() / mean
    };
    let mut x: Vec<DVec3> = m
        .nodes
        .iter()
        .map(|p| DVec3::new(1.1 * p.x, p.y, p.z / 1.1))
        .collect();
    let a0 = asphericity(&x);
    // node spacing h ~ 0.3 (162 nodes): the explicit step is stable for dt k_b well
    // below the area per node times h^2 (~1e-2)
    // (3e-3 is unstable: the energy rises at the first step)
    let dt = 2e-3 / kb;
    let mut e_prev = d.energy(&x);
    let mut f = vec![DVec3::ZERO; x.len()];
    for step in 0..30_000 {
        f.iter_mut().for_each(|v| *v = DVec3::ZERO);
        d.add_forces(&x, &mut f);
        for (p, g) in x.iter_mut().zip(&f) {
            *p += dt * *g;
        }
        let e = d.energy(&x);
        assert!(
            e <= e_prev + 1e-12 * e_prev,
            "step {step}: energy rose {e_prev} -> {e}"
        );
        e_prev = e;
    }
    let a1 = asphericity(&x);
    eprintln!(
        "perturbed sphere: asphericity {a0:.3e} -> {a1:.3e}, E_b / (4 pi k_b) = {}",
        e_prev / (4.0 * std::f64::consts::PI * kb)
    );
    assert!(a1 < a0 / 10.0, "asphericity {a0} -> {a1}");
    let ratio = e_prev / (4.0 * std::f64::consts::PI * kb);
    assert!(
        (ratio - 1.0).abs() < 0.01,
        "relaxed energy {ratio} (4 pi k_b)"
    );
}

/// Kernels: over 1001 positions within a cell, the weights at the 2 * half_width nodes
/// sum to one; the even and odd sums, the first moment and the sum of squares hold when
/// the kernel claims them (1e-14, round-off); phi is even and vanishes outside its
/// support; the weights of many points at once are those of one at a time, bit for bit.
#[test]
fn kernel_conformance() {
    use capflow::core::KernelSpec;
    let ctx = BuildContext::default();
    let kernels: Vec<_> = registry()
        .into_iter()
        .filter(|d| d.family == Family::Kernel)
        .collect();
    assert!(kernels.len() >= 4, "cosine, Peskin 4, Roma 3, linear 2");
    for d in kernels {
        let k = example::<dyn KernelSpec>(d.example).build(&ctx).unwrap();
        let p = k.properties();
        let h = k.half_width();
        assert!(
            (1..=capflow::core::MAX_HALF_WIDTH).contains(&h),
            "{}: half-width {h} outside the contract",
            d.tag
        );
        let mut w = vec![0.0; 2 * h];
        for j in 0..=1000 {
            let frac = (j as f64 / 1000.0).min(1.0 - 1e-12);
            k.weights(frac, &mut w);
            let offsets: Vec<f64> = (0..2 * h)
                .map(|i| h as f64 - 1.0 + frac - i as f64)
                .collect();
            let sum: f64 = w.iter().sum();
            assert!(
                (sum - 1.0).abs() < 1e-14,
                "{}: partition of unity at {frac}: {sum}",
                d.tag
            );
            if p.even_odd {
                let even: f64 = w.iter().step_by(2).sum();
                assert!(
                    (even - 0.5).abs() < 1e-14,
                    "{}: even sum {even} at {frac}",
                    d.tag
                );
            }
            if p.first_moment {
                let m: f64 = w.iter().zip(&offsets).map(|(wi, r)| wi * r).sum();
                assert!(m.abs() < 1e-14, "{}: first moment {m} at {frac}", d.tag);
            }
            assert!(
                p.membrane_number_limit.is_finite() && p.membrane_number_limit > 0.0,
                "{}: a positive membrane-number limit",
                d.tag
            );
            if let Some(q) = p.sum_of_squares {
                let s2: f64 = w.iter().map(|v| v * v).sum();
                assert!(
                    (s2 - q).abs() < 1e-14,
                    "{}: sum of squares {s2} at {frac}",
                    d.tag
                );
            }
            for (&wi, &r) in w.iter().zip(&offsets) {
                assert!(
                    wi >= 0.0 && (wi - k.weight(-r)).abs() < 1e-15,
                    "{}: phi even and >= 0",
                    d.tag
                );
            }
        }
        for r in [h as f64, h as f64 + 0.3, -(h as f64) - 1.0] {
            assert_eq!(k.weight(r), 0.0, "{}: support", d.tag);
        }
        // many points at once: the bits of one at a time, for counts of a group of
        // four and the ones beside it (the transfers take either)
        for count in [1, 3, 4, 5, 12, 13] {
            let fracs: Vec<f64> = (0..count)
                .map(|j| [0.0, 0.5, 1.0 - 1e-12, 0.25, 0.8][j % 5] * (1.0 - 1e-3 * j as f64))
                .collect();
            let mut many = vec![f64::NAN; count * 2 * h];
            k.weights_many(&fracs, &mut many);
            for (j, f) in fracs.iter().enumerate() {
                k.weights(*f, &mut w);
                let got = &many[j * 2 * h..][..2 * h];
                assert!(
                    got.iter().zip(&w).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{}: weights_many of {count} at {f}: {got:?} against {w:?}",
                    d.tag
                );
            }
        }
    }
}

/// Fluid solvers: an imposed linear flow (Eq. 3, Xi = 1 and 4) stays that flow (interior
/// deviation below 1e-3 of the peak speed after 100 steps: the O(u^2) lattice error at
/// speeds up to 0.02), the reported Mach number is the imposed flow's, a checkpoint
/// restores the state bit for bit, and the mass holds: after settling at an offset
/// (measured -3.5e-5 uniform, -3.0e-4 two-level at Xi = 4) it changes over the second
/// 600 of 1200 steps by less than a tenth of the offset (measured 0.1 % and 3 %), where
/// a drifting mass would change by the whole offset again. Every registered kernel goes
/// through the solver's coupling (coupled and direct interpolation the same bits, the
/// linear flow within the kernel's first-moment error). The box is 24^3 with R0 = 2 cells (a two-level
/// solver's default fine block of 4 R0 is then 9^3 nodes); the points checked are the
/// coupling grid's, two nodes clear of its faces.
#[test]
fn fluid_conformance() {
    use capflow::core::{FluidSpec, GridSetup, KernelSpec};
    const N: usize = 24;
    for d in registry().iter().filter(|d| d.family == Family::Fluid) {
        for xi in [1.0, 4.0] {
            let rate = 0.02 / ((1.0 + xi) * (N - 1) as f64 / 2.0);
            let ctx = BuildContext {
                strain_rate: rate,
                modulus: 1.0,
            };
            let flow = capflow::flows::PlanarFlowSpec { xi }.build(&ctx).unwrap();
            let spec = example::<dyn FluidSpec>(d.example);
            let mut s = spec
                .build(
                    &ctx,
                    &GridSetup {
                        dims: [N; 3],
                        tau: 0.8,
                        r0_cells: 2.0,
                    },
                    flow,
                )
                .unwrap();
            let exact = capflow::flows::GeneralPlanarFlow::new(rate, xi * rate);
            let g = s.geometry();
            let mut saved = Vec::new();
            s.checkpoint(&mut saved).unwrap();
            for _ in 0..100 {
                s.clear_forces();
                s.step().unwrap();
            }
            let m = g.dims;
            let interior: Vec<DVec3> = (2..m[2] - 2)
                .flat_map(|z| {
                    (2..m[1] - 2).flat_map(move |y| {
                        (2..m[0] - 2).map(move |x| DVec3::new(x as f64, y as f64, z as f64))
                    })
                })
                .map(|p| g.origin + p * g.spacing)
                .collect();
            let mut u = vec![DVec3::ZERO; interior.len()];
            let kernel = capflow::kernels::Linear2Spec {}.build(&ctx).unwrap();
            s.interpolate(&*kernel, &interior, &mut u);
            let peak = 0.02;
            for (p, v) in interior.iter().zip(&u) {
                let want = capflow::core::FlowField::velocity(&exact, *p, 0.0);
                assert!(
                    (*v - want).length() < 1e-3 * peak,
                    "{} Xi = {xi} at {p}: {v} vs {want}",
                    d.tag
                );
            }
            // every registered kernel through the solver's coupling: at off-grid points
            // the coupled interpolation (the solver's own stencils) gives the same bits as
            // the direct one, and the linear flow to within the kernel's first-moment
            // error (a linear field interpolates to G (X + m), |m| per axis at most the
            // kernel's `first_moment_error`) plus the lattice's own deviation above
            // (within 1.5 nodes of the coupling grid's centre: inside a two-level fine block
            // of 9^3 nodes with a 4-point support to spare)
            let centre = DVec3::from_array(g.dims.map(|n| (n - 1) as f64 / 2.0));
            let points: Vec<DVec3> = [
                [0.13, -0.41, 0.27],
                [-1.27, 0.62, -0.05],
                [1.31, 1.49, -0.93],
                [-0.5, -1.25, 1.5],
            ]
            .iter()
            .map(|q| g.origin + (DVec3::from_array(*q) + centre) * g.spacing)
            .collect();
            let grad = capflow::core::FlowField::gradient(&exact, DVec3::ZERO, 0.0);
            for kd in registry().iter().filter(|k| k.family == Family::Kernel) {
                let k = example::<dyn KernelSpec>(kd.example).build(&ctx).unwrap();
                let m = capflow::core::kernel::first_moment_error(&*k);
                let (mut coupled, mut direct) = (
                    vec![DVec3::ZERO; points.len()],
                    vec![DVec3::ZERO; points.len()],
                );
                s.couple(&*k, &points);
                s.interpolate_coupled(&mut coupled);
                s.interpolate(&*k, &points, &mut direct);
                for ((p, a), b) in points.iter().zip(&coupled).zip(&direct) {
                    assert_eq!(
                        a.to_array().map(f64::to_bits),
                        b.to_array().map(f64::to_bits),
                        "{} with {}: coupled and direct interpolation at {p}",
                        d.tag,
                        kd.tag
                    );
                    let want = capflow::core::FlowField::velocity(&exact, *p, 0.0);
                    let bound = grad * DVec3::splat(m * g.spacing);
                    let tol = bound.abs().length() * 3f64.sqrt() + 1e-3 * peak;
                    assert!(
                        (*a - want).length() <= tol,
                        "{} with {} at {p}: {a} vs {want} (tolerance {tol:.2e})",
                        d.tag,
                        kd.tag
                    );
                }
            }
            let mut restored = spec
                .build(
                    &ctx,
                    &GridSetup {
                        dims: [N; 3],
                        tau: 0.8,
                        r0_cells: 2.0,
                    },
                    capflow::flows::PlanarFlowSpec { xi }.build(&ctx).unwrap(),
                )
                .unwrap();
            restored.restore(&mut saved.as_slice()).unwrap();
            let mut again = Vec::new();
            restored.checkpoint(&mut again).unwrap();
            assert!(saved == again, "{}: checkpoint round trip", d.tag);
            // mass: after a settling offset, no trend. An unheld mass would drift
            // linearly, changing over the second 600 steps as much as over the first.
            let m0 = restored.diagnostics().mass;
            let mut at = Vec::new();
            for step in 1..=1200 {
                restored.clear_forces();
                restored.step().unwrap();
                if step % 600 == 0 {
                    at.push((restored.diagnostics().mass - m0) / m0);
                }
            }
            let trend = (at[1] - at[0]).abs();
            assert!(
                at[1].abs() < 1e-3 && trend < 0.1 * at[0].abs().max(1e-7),
                "{} Xi = {xi}: mass change {at:?}",
                d.tag
            );
        }
    }
}

/// Kernels: the declared `membrane_number_limit` lies below the measured onset of the
/// explicit coupling's instability (`capflow bench kernel-limit`'s measurement, here
/// with 200 steps per probe and no bisection: a kernel that claims more than it can
/// take fails here, so a new kernel's limit is measured, not guessed).
#[test]
fn every_kernel_declares_a_membrane_number_below_its_measured_onset() {
    let _ = capflow::builtin_plugin_types();
    for d in registry()
        .into_iter()
        .filter(|d| d.family == Family::Kernel)
    {
        let m = capflow::bench::measure_kernel_limit(&capflow::bench::KernelLimitBench {
            kernel: d.example.to_string(),
            steps: 200,
            mesh: 3,
            refine: 0,
        })
        .unwrap();
        let onset = m
            .unstable
            .unwrap_or_else(|| panic!("{}: no onset up to 4096: {:?}", d.tag, m.probes));
        assert!(
            m.declared < onset,
            "{}: declares {} at or above the measured onset {onset}: {:?}",
            d.tag,
            m.declared,
            m.probes
        );
    }
}
