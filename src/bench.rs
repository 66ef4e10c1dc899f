//! `capflow bench`: throughput of the fluid step and of the membrane forces, measured
//! (never asserted in tests). Each figure is the median of several repetitions, since
//! the machine is shared and noisy.

use crate::commands::CommandError;
use capflow_core::glam::DVec3;
use capflow_core::{BuildContext, LawSpec};
use capflow_lbm::Storage;
use capflow_lbm::{Collision, UniformBlock};
use capflow_membrane::{Membrane, Mesh, Parallelism};
use std::fmt::Write as _;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool, CommandError> {
    if threads == Some(0) {
        return Err(CommandError::Input("--threads: must be at least 1".into()));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| CommandError::Failed(format!("cannot start the thread pool: {e}")))
}

/// Options of `capflow bench lbm`.
#[derive(Clone, Debug)]
pub struct LbmBench {
    /// Box side N (sites).
    pub n: usize,
    /// Time steps per repetition.
    pub steps: usize,
    /// Population storage, `f64` or `f32` (f_i - w_i in single precision).
    pub precision: String,
    /// `bgk` or `trt`.
    pub collision: String,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Repetitions; the median is reported.
    pub repeat: usize,
}

/// A periodic N^3 box at rest plus a small perturbation, whole steps timed. The
/// report's last line is `MLUPS <median>` (million lattice-site updates per second).
pub fn lbm(o: &LbmBench) -> Result<String, CommandError> {
    if o.n < 2 || o.steps == 0 || o.repeat == 0 {
        return Err(CommandError::Input(
            "--n must be >= 2, --steps and --repeat >= 1".into(),
        ));
    }
    let collision = match o.collision.as_str() {
        "bgk" => Collision::Bgk,
        "trt" => Collision::Trt { magic: 3.0 / 16.0 },
        other => {
            return Err(CommandError::Input(format!(
                "--collision {other}: expected bgk or trt"
            )))
        }
    };
    let pool = pool(o.threads)?;
    match o.precision.as_str() {
        "f64" => Ok(run_lbm::<f64>(o, collision, &pool)),
        "f32" => Ok(run_lbm::<f32>(o, collision, &pool)),
        other => Err(CommandError::Input(format!(
            "--precision {other}: expected f64 or f32"
        ))),
    }
}

/// The benchmark's state: a periodic N^3 box, tau = 0.8, at rest plus a smooth
/// perturbation of amplitude 1e-3 in each velocity component. Shared with the criterion
/// benchmark (`benches/lbm.rs`) so both measure the same thing.
pub fn benchmark_block<S: Storage>(n: usize, collision: Collision) -> UniformBlock<S> {
    let mut lat = UniformBlock::<S>::new([n; 3], 0.8, collision);
    let k = 2.0 * std::f64::consts::PI / n as f64;
    lat.initialise(|[x, y, z]| {
        let u = [
            1e-3 * (k * y as f64).sin(),
            1e-3 * (k * z as f64).sin(),
            1e-3 * (k * x as f64).sin(),
        ];
        (1.0, u, [[0.0; 3]; 3])
    });
    lat
}

fn run_lbm<S: Storage>(o: &LbmBench, collision: Collision, pool: &rayon::ThreadPool) -> String {
    let mut lat = benchmark_block::<S>(o.n, collision);
    let sites = (o.n * o.n * o.n) as f64;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "lbm: periodic {}^3, D3Q19 {}, {}, two arrays, {} thread(s), {} steps x {} repetitions",
        o.n,
        o.collision,
        S::NAME,
        pool.current_num_threads(),
        o.steps,
        o.repeat
    );
    let mut rates = Vec::with_capacity(o.repeat);
    pool.install(|| lat.step()); // warm-up: first touch, thread start
    for r in 0..o.repeat {
        let t = Instant::now();
        pool.install(|| (0..o.steps).for_each(|_| lat.step()));
        let mlups = sites * o.steps as f64 / t.elapsed().as_secs_f64() / 1e6;
        let _ = writeln!(out, "  repetition {}: {mlups:.2} MLUPS", r + 1);
        rates.push(mlups);
    }
    let m = median(rates);
    let _ = writeln!(out, "one step: {:.3} ms", sites / m / 1e3);
    let _ = writeln!(out, "MLUPS {m:.2}");
    out
}

/// Options of `capflow bench membrane`.
#[derive(Clone, Debug)]
pub struct MembraneBench {
    /// Subdivision level (8 * 4^n elements).
    pub n: u32,
    /// Law tag.
    pub law: String,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Evaluations per repetition.
    pub evaluations: usize,
    /// Repetitions; the median is reported.
    pub repeat: usize,
    /// Also time one step of an N^3 fluid block as `capflow run` drives it (the default
    /// `lbm_uniform`: TRT, f64, Zou-He faces with the planar flow) and report the
    /// membrane's share of it; 0 skips. The seed's fine block is 48^3.
    pub fluid_n: usize,
}

/// Finite-element force evaluation of the seed's capsule mesh, deformed by a shear.
pub fn membrane(o: &MembraneBench) -> Result<String, CommandError> {
    if o.n > 8 || o.evaluations == 0 || o.repeat == 0 {
        return Err(CommandError::Input(
            "--n must be <= 8, --evaluations and --repeat >= 1".into(),
        ));
    }
    let spec: Box<dyn LawSpec> = toml::Value::Table(toml::toml! { type = (o.law.clone()) })
        .try_into()
        .map_err(|e| CommandError::Input(format!("--law {}: {e}", o.law)))?;
    let law = spec
        .build(&BuildContext {
            strain_rate: 0.5,
            modulus: 1.0,
        })
        .map_err(|e| CommandError::Input(format!("--law {}: {e}", o.law)))?;
    let pool = pool(o.threads)?;
    let reference = Mesh::capsule(o.n, 1.0, 10.0 / 11.0, 1.0, std::f64::consts::FRAC_PI_4);
    let x: Vec<DVec3> = reference
        .nodes
        .iter()
        .map(|p| DVec3::new(p.x + 0.2 * p.y, 0.95 * p.y, p.z))
        .collect();
    let mut m = Membrane::new(&reference);
    let mut f = vec![DVec3::ZERO; x.len()];
    let mut out = String::new();
    let _ = writeln!(
        out,
        "membrane: {} elements, {} nodes, law {}, {} thread(s)",
        m.element_count(),
        m.node_count(),
        o.law,
        pool.current_num_threads()
    );
    let mut times = Vec::with_capacity(o.repeat);
    pool.install(|| m.forces(&*law, &x, &mut f, Parallelism::Rayon));
    for _ in 0..o.repeat {
        let t = Instant::now();
        pool.install(|| {
            (0..o.evaluations).for_each(|_| m.forces(&*law, &x, &mut f, Parallelism::Rayon))
        });
        times.push(t.elapsed().as_secs_f64() / o.evaluations as f64);
    }
    let t = median(times);
    let _ = writeln!(
        out,
        "per element: {:.2} ns",
        t / m.element_count() as f64 * 1e9
    );
    if o.fluid_n > 0 {
        let step = fluid_step(o.fluid_n, &pool, o.repeat)?;
        let _ = writeln!(
            out,
            "fluid step {n}^3 (lbm_uniform: TRT, f64, Zou-He faces): {:.4} ms; membrane forces = {:.1} % of it",
            step * 1e3,
            100.0 * t / step,
            n = o.fluid_n
        );
    }
    let _ = writeln!(out, "forces_ms {:.4}", t * 1e3);
    Ok(out)
}

/// Median time of one whole step (boundaries included) of an n^3 block of the default
/// fluid plugin carrying the planar flow.
fn fluid_step(n: usize, pool: &rayon::ThreadPool, repeat: usize) -> Result<f64, CommandError> {
    use capflow_core::{FlowSpec, FluidSpec, GridSetup};
    let ctx = BuildContext {
        strain_rate: 1e-4,
        modulus: 1.0,
    };
    let bad = |e: capflow_core::CoreError| CommandError::Failed(format!("fluid block: {e}"));
    let flow = capflow_flows::PlanarFlowSpec { xi: 1.0 }
        .build(&ctx)
        .map_err(bad)?;
    let mut fluid = capflow_lbm::UniformLbmSpec {
        collision: "trt".into(),
        magic: 3.0 / 16.0,
        precision: "f64".into(),
        boundary: "zou_he".into(),
    }
    .build(
        &ctx,
        &GridSetup {
            dims: [n; 3],
            tau: 1.0,
        },
        flow,
    )
    .map_err(bad)?;
    let steps = 10;
    let mut times = Vec::with_capacity(repeat);
    pool.install(|| -> Result<(), CommandError> {
        fluid.step().map_err(bad)?;
        for _ in 0..repeat {
            let t = Instant::now();
            for _ in 0..steps {
                fluid.step().map_err(bad)?;
            }
            times.push(t.elapsed().as_secs_f64() / steps as f64);
        }
        Ok(())
    })?;
    Ok(median(times))
}
