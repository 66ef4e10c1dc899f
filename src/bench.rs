//! `capflow bench`: throughput of the fluid step and of the membrane forces, measured
//! (never asserted in tests). Each figure is the median of several repetitions, since
//! the machine is shared and noisy.

use crate::commands::CommandError;
use capflow_core::glam::DVec3;
use capflow_core::{BuildContext, LawSpec};
use capflow_lbm::Storage;
use capflow_lbm::{AxisBoundary, Collision, InPlaceBlock, Sweep, UniformBlock};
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
    /// Population storage.
    pub precision: BenchPrecision,
    /// Collision operator (TRT with the magic 3/16).
    pub collision: BenchCollision,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Repetitions; the median is reported.
    pub repeat: usize,
    /// How the step sweeps the block ([`capflow_lbm::Sweep`]).
    pub sweep: BenchSweep,
    /// The box faces.
    pub faces: BenchFaces,
    /// Two arrays or one in place (None: the faster for the faces on this CPU).
    pub pattern: Option<Pattern>,
    /// The widest instruction set the kernel may use (None: the widest detected).
    pub isa: Option<BenchIsa>,
    /// Store every site's velocity every step (false: none, the blocks'
    /// `set_velocity_rows` with no rows).
    pub velocity_field: bool,
}

/// Names shared by the command line and the report.
macro_rules! bench_choice {
    ($(#[$m:meta])* $t:ident { $($(#[$vm:meta])* $v:ident => $name:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
        pub enum $t {
            $($(#[$vm])* #[value(name = $name)] $v,)+
        }
        impl std::fmt::Display for $t {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(match self { $(Self::$v => $name,)+ })
            }
        }
    };
}

bench_choice!(
    /// `--precision`.
    BenchPrecision {
        /// f64 populations.
        F64 => "f64",
        /// f32 populations (f_i - w_i).
        F32 => "f32",
    }
);
bench_choice!(
    /// `--collision`.
    BenchCollision {
        /// Single relaxation time.
        Bgk => "bgk",
        /// Two relaxation times, magic 3/16.
        Trt => "trt",
    }
);
bench_choice!(
    /// `--sweep`.
    BenchSweep {
        /// Fused, the widest vector build the CPU has.
        Simd => "simd",
        /// Fused, portable.
        Fused => "fused",
        /// One pass over a row per quantity (the reference).
        Passes => "passes",
    }
);
bench_choice!(
    /// `--faces`.
    BenchFaces {
        /// Periodic.
        Periodic => "periodic",
        /// Zou-He faces driven by the planar flow (Xi = 1).
        ZouHe => "zou-he",
    }
);
bench_choice!(
    /// `--pattern`.
    Pattern {
        /// Two arrays, pull ([`UniformBlock`]; every boundary).
        Ab => "ab",
        /// One array in place, the AA pattern ([`capflow_lbm::InPlaceBlock`]).
        Aa => "aa",
    }
);

bench_choice!(
    /// `--isa`.
    BenchIsa {
        /// AVX-512F (eight f64, sixteen f32 lanes).
        Avx512 => "avx512",
        /// AVX2 and FMA (four f64, eight f32 lanes).
        Avx2 => "avx2",
        /// No vector build.
        Portable => "portable",
    }
);

/// An N^3 box at rest plus a small perturbation (periodic), or at the imposed planar
/// flow (Zou-He faces), whole steps timed. The report's last line is `MLUPS <median>`
/// (million lattice-site updates per second).
pub fn lbm(o: &LbmBench) -> Result<String, CommandError> {
    if o.n < 2 || o.steps == 0 || o.repeat == 0 {
        return Err(CommandError::Input(
            "--n must be >= 2, --steps and --repeat >= 1".into(),
        ));
    }
    if let Some(isa) = o.isa {
        use capflow_lbm::isa::{limit_isa, Isa};
        let isa = match isa {
            BenchIsa::Avx512 => Isa::Avx512,
            BenchIsa::Avx2 => Isa::Avx2,
            BenchIsa::Portable => Isa::Portable,
        };
        if Isa::detected() < isa {
            return Err(CommandError::Input(format!(
                "--isa {}: this CPU has only {}",
                isa.name(),
                Isa::detected().name()
            )));
        }
        limit_isa(isa);
    }
    let collision = match o.collision {
        BenchCollision::Bgk => Collision::Bgk,
        BenchCollision::Trt => Collision::Trt { magic: 3.0 / 16.0 },
    };
    let sweep = match o.sweep {
        BenchSweep::Simd => Sweep::FusedSimd,
        BenchSweep::Fused => Sweep::Fused,
        BenchSweep::Passes => Sweep::Passes,
    };
    if o.faces == BenchFaces::ZouHe && o.n < 3 {
        return Err(CommandError::Input("--faces zou-he needs --n >= 3".into()));
    }
    let pool = pool(o.threads)?;
    Ok(match o.precision {
        BenchPrecision::F64 => run_lbm::<f64>(o, collision, sweep, &pool),
        BenchPrecision::F32 => run_lbm::<f32>(o, collision, sweep, &pool),
    })
}

/// The benchmark's state: a periodic N^3 box, tau = 0.8, at rest plus a smooth
/// perturbation of amplitude 1e-3 in each velocity component. Shared with the criterion
/// benchmark (`benches/lbm.rs`) so both measure the same thing.
pub fn benchmark_block<S: Storage>(n: usize, collision: Collision) -> UniformBlock<S> {
    let mut lat = UniformBlock::<S>::new([n; 3], 0.8, collision);
    lat.initialise(benchmark_state(n));
    lat
}

/// The benchmark's initial state (rho, u, grad u) of site x.
#[allow(clippy::type_complexity)]
pub fn benchmark_state(n: usize) -> impl Fn([usize; 3]) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let k = 2.0 * std::f64::consts::PI / n as f64;
    move |[x, y, z]| {
        let u = [
            1e-3 * (k * y as f64).sin(),
            1e-3 * (k * z as f64).sin(),
            1e-3 * (k * x as f64).sin(),
        ];
        (1.0, u, [[0.0; 3]; 3])
    }
}

/// The seed's boundary: an N^3 block with Zou-He faces on all six sides driven by the
/// planar flow of Eq. (3) (Xi = 1, peak speed 0.05 at the corners), started at it.
pub fn zou_he_block<S: Storage>(n: usize, collision: Collision) -> UniformBlock<S> {
    let (c, flow) = zou_he_flow(n);
    let mut lat = UniformBlock::<S>::new([n; 3], 0.8, collision)
        .with_boundaries([AxisBoundary::Velocity; 3])
        .with_imposed_flow(flow, [c; 3]);
    lat.initialise_to_imposed_flow();
    lat
}

/// [`zou_he_block`] on the in-place block.
pub fn zou_he_in_place<S: Storage>(n: usize, collision: Collision) -> InPlaceBlock<S> {
    let (c, flow) = zou_he_flow(n);
    let mut lat = InPlaceBlock::<S>::new([n; 3], 0.8, collision)
        .with_boundaries([AxisBoundary::Velocity; 3])
        .with_imposed_flow(flow, [c; 3]);
    lat.initialise_to_imposed_flow();
    lat
}

/// The centre of an N^3 block and the planar flow of [`zou_he_block`].
fn zou_he_flow(n: usize) -> (f64, Box<dyn capflow_core::FlowField>) {
    let c = (n - 1) as f64 / 2.0;
    let s = 0.05 / (c * 2f64.sqrt());
    (c, Box::new(capflow_flows::GeneralPlanarFlow::new(s, s)))
}

fn run_lbm<S: Storage>(
    o: &LbmBench,
    collision: Collision,
    sweep: Sweep,
    pool: &rayon::ThreadPool,
) -> String {
    // in place where the vector kernel runs (the portable kernel in place is slower than
    // the two-array row passes)
    let vector = sweep == Sweep::FusedSimd && capflow_lbm::isa::has_avx2();
    let pattern = o
        .pattern
        .unwrap_or(if vector { Pattern::Aa } else { Pattern::Ab });
    // the rows whose velocities the steps store: every row, or none
    let rows = (!o.velocity_field).then_some((0..0, 0..0));
    let mut lat: Box<dyn FnMut() + Send> = if pattern == Pattern::Aa && o.faces == BenchFaces::ZouHe
    {
        let mut b = zou_he_in_place::<S>(o.n, collision).with_sweep(sweep);
        b.fields_mut().set_velocity_rows(rows);
        Box::new(move || b.step())
    } else if pattern == Pattern::Aa {
        let mut b = InPlaceBlock::<S>::new([o.n; 3], 0.8, collision).with_sweep(sweep);
        b.initialise(benchmark_state(o.n));
        b.fields_mut().set_velocity_rows(rows);
        Box::new(move || b.step())
    } else if o.faces == BenchFaces::ZouHe {
        let mut b = zou_he_block::<S>(o.n, collision).with_sweep(sweep);
        b.fields_mut().set_velocity_rows(rows);
        Box::new(move || b.step())
    } else {
        let mut b = benchmark_block::<S>(o.n, collision).with_sweep(sweep);
        b.fields_mut().set_velocity_rows(rows);
        Box::new(move || b.step())
    };
    let sites = (o.n * o.n * o.n) as f64;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "lbm: {}^3, {} faces, D3Q19 {}, {}, pattern {} ({}{}), sweep {} ({}), velocity field {}, {} thread(s), {} steps x {} repetitions",
        o.n,
        o.faces,
        o.collision,
        S::NAME,
        pattern,
        if pattern == Pattern::Aa { "one array in place" } else { "two arrays" },
        if o.pattern.is_none() { ", the default here" } else { "" },
        o.sweep,
        match (sweep, capflow_lbm::isa::isa()) {
            (Sweep::FusedSimd, capflow_lbm::isa::Isa::Portable) => "no vector build here: portable",
            (Sweep::FusedSimd, isa) => isa.name(),
            _ => "portable",
        },
        if o.velocity_field {
            "stored every step"
        } else {
            "not stored"
        },
        pool.current_num_threads(),
        o.steps,
        o.repeat
    );
    let mut rates = Vec::with_capacity(o.repeat);
    // warm-up: first touch, thread start (two steps: the in-place block alternates)
    pool.install(|| (0..2).for_each(|_| lat()));
    for r in 0..o.repeat {
        let t = Instant::now();
        pool.install(|| (0..o.steps).for_each(|_| lat()));
        let mlups = sites * o.steps as f64 / t.elapsed().as_secs_f64() / 1e6;
        let _ = writeln!(out, "  repetition {}: {mlups:.2} MLUPS", r + 1);
        rates.push(mlups);
    }
    let m = median(rates);
    let _ = writeln!(out, "one step: {:.3} ms", sites / m / 1e3);
    // two arrays: each update reads 19 populations, writes 19 (plus the read for
    // ownership of the written line); in place: reads and writes 19; with the field,
    // the site's velocity (3 f64, with its read for ownership)
    let per = if pattern == Pattern::Aa { 2 } else { 3 };
    let field = if o.velocity_field { 2 * 24 } else { 0 };
    let bytes = (per * 19 * std::mem::size_of::<S>() + field) as f64;
    let _ = writeln!(
        out,
        "memory traffic: {bytes:.0} B per update ({}{}): {:.1} GB/s",
        if pattern == Pattern::Aa {
            "in place"
        } else {
            "two arrays with write-allocate"
        },
        if o.velocity_field {
            ", velocity field"
        } else {
            ""
        },
        m * 1e6 * bytes / 1e9
    );
    let _ = writeln!(out, "MLUPS {m:.2}");
    out
}

/// `capflow bench memory`: the bandwidth of a copy (counted as real traffic: read,
/// write and the read for ownership of the written line) and of an in-place update
/// (read and write) over arrays of `mib` MiB, medians of `repeat`, and the D3Q19
/// roofline they imply: two arrays move 3 x 19 populations per update, one array in
/// place 2 x 19 (the velocity field not counted).
pub fn memory(mib: usize, threads: Option<usize>, repeat: usize) -> Result<String, CommandError> {
    use rayon::prelude::*;
    if mib == 0 || repeat == 0 {
        return Err(CommandError::Input(
            "--mib and --repeat must be >= 1".into(),
        ));
    }
    let pool = pool(threads)?;
    let n = mib << 17; // f64 elements
    const CHUNK: usize = 1 << 15;
    let (copy, update) = pool.install(|| {
        // first touch by the threads that use the pages
        let mut a = vec![0.0f64; n];
        let mut b = vec![0.0f64; n];
        a.par_chunks_mut(CHUNK).for_each(|c| c.fill(1.0));
        b.par_chunks_mut(CHUNK).for_each(|c| c.fill(2.0));
        let (mut copy, mut update) = (Vec::new(), Vec::new());
        for _ in 0..repeat {
            let t = Instant::now();
            // `+ 0.0` keeps it a loop of loads and stores (no library copy, which may
            // bypass the cache)
            b.par_chunks_mut(CHUNK)
                .zip(a.par_chunks(CHUNK))
                .for_each(|(d, s)| d.iter_mut().zip(s).for_each(|(d, s)| *d = *s + 0.0));
            copy.push(3.0 * 8.0 * n as f64 / t.elapsed().as_secs_f64() / 1e9);
            let t = Instant::now();
            a.par_chunks_mut(CHUNK)
                .for_each(|c| c.iter_mut().for_each(|v| *v = *v * 0.999_999 + 1e-9));
            update.push(2.0 * 8.0 * n as f64 / t.elapsed().as_secs_f64() / 1e9);
        }
        std::hint::black_box((&a, &b));
        (median(copy), median(update))
    });
    let mut out = String::new();
    let _ = writeln!(
        out,
        "memory: {mib} MiB arrays, {} thread(s), medians of {repeat}",
        pool.current_num_threads()
    );
    let _ = writeln!(
        out,
        "copy (read + write + read for ownership): {copy:.1} GB/s"
    );
    let _ = writeln!(out, "in-place update (read + write): {update:.1} GB/s");
    let ab = |b: usize| copy * 1e3 / (3 * 19 * b) as f64;
    let aa = |b: usize| update * 1e3 / (2 * 19 * b) as f64;
    let _ = writeln!(
        out,
        "D3Q19 roofline: two arrays {:.0} MLUPS (f64, 456 B/update), {:.0} (f32); one array in place {:.0} (f64, 304 B), {:.0} (f32)",
        ab(8),
        ab(4),
        aa(8),
        aa(4)
    );
    let _ = writeln!(out, "ROOFLINE_MLUPS {:.1} {:.1}", ab(8), aa(8));
    Ok(out)
}

/// A plugin spec from a command-line argument: an inline TOML table
/// (`{ type = "skalak", C = 2.0 }`), or a bare tag, read as `example` when given (a
/// plugin's documented example) and as `{ type = "<tag>" }` otherwise.
fn inline_spec<T: ?Sized>(
    option: &str,
    arg: &str,
    example: Option<&str>,
) -> Result<Box<T>, CommandError>
where
    Box<T>: serde::de::DeserializeOwned,
{
    let table = if arg.trim_start().starts_with('{') {
        arg.to_string()
    } else {
        example.map_or_else(|| format!("{{ type = \"{arg}\" }}"), str::to_string)
    };
    let doc: toml::Table = format!("spec = {table}")
        .parse()
        .map_err(|e: toml::de::Error| {
            CommandError::Input(format!(
                "{option} {arg}: not an inline TOML table: {}",
                one_line(&e.to_string())
            ))
        })?;
    doc["spec"]
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| {
            CommandError::Input(format!("{option} {arg}: {}", one_line(&e.to_string())))
        })
}

/// The message of a multi-line parser error on one line.
fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Options of `capflow bench membrane`.
#[derive(Clone, Debug)]
pub struct MembraneBench {
    /// Subdivision level (8 * 4^n elements).
    pub n: u32,
    /// Law: a tag or an inline spec (`{ type = "skalak", C = 2.0 }`).
    pub law: String,
    /// A bending plugin timed beside the law: an inline spec, or a tag (built from the
    /// plugin's documented example).
    pub bending: Option<String>,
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
    let spec: Box<dyn LawSpec> = inline_spec("--law", &o.law, None)?;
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
    if let Some(arg) = &o.bending {
        // a bare tag is built from the plugin's documented example (k_b is required)
        let example = capflow_core::plugin::find(arg)
            .filter(|d| d.family == capflow_core::Family::Bending)
            .map(|d| d.example);
        let spec: Box<dyn capflow_core::BendingSpec> = inline_spec("--bending", arg, example)?;
        let tag = spec.typetag_name();
        let mut model = spec
            .build(&capflow_core::BendingContext {
                modulus: 1.0,
                length: 1.0,
                nodes: &reference.nodes,
                triangles: &reference.triangles,
            })
            .map_err(|e| CommandError::Input(format!("--bending {arg}: {e}")))?;
        let mut times = Vec::with_capacity(o.repeat);
        for _ in 0..o.repeat {
            let t = Instant::now();
            pool.install(|| {
                for _ in 0..o.evaluations {
                    model.add_forces(&x, &mut f);
                }
            });
            times.push(t.elapsed().as_secs_f64() / o.evaluations as f64);
        }
        let tb = median(times);
        let _ = writeln!(
            out,
            "bending {} ({}): per element {:.2} ns, {:.4} ms per evaluation ({:.2}x the law's forces)",
            tag,
            example.unwrap_or(arg),
            tb / m.element_count() as f64 * 1e9,
            tb * 1e3,
            tb / t
        );
        let _ = writeln!(out, "bending_ms {:.4}", tb * 1e3);
    }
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
        collision: capflow_lbm::CollisionChoice::Trt,
        magic: 3.0 / 16.0,
        precision: capflow_lbm::Precision::F64,
        boundary: capflow_lbm::Faces::ZouHe,
        face_mass_correction: true,
    }
    .build(
        &ctx,
        &GridSetup {
            dims: [n; 3],
            tau: 1.0,
            r0_cells: n as f64 / 10.0,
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

/// Options of `capflow bench two-level`.
#[derive(Clone, Debug)]
pub struct TwoLevelBench {
    /// R0 in fine lattice spacings.
    pub r0: f64,
    /// Box side in R0.
    pub box_r0: f64,
    /// Fine-block side in R0.
    pub fine_block: f64,
    /// Fine time steps per repetition.
    pub steps: usize,
    /// Fine time steps before the error is read and the timing starts.
    pub warmup: usize,
    /// Fine relaxation time.
    pub tau: f64,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Repetitions; the median is reported.
    pub repeat: usize,
    /// The two-level blocks' and the uniform lattice's memory pattern (None: what the
    /// scenarios run on this CPU).
    pub pattern: Option<Pattern>,
    /// Whether the uniform lattice is built, timed and compared (false: the two-level
    /// lattice alone, no SPEEDUP line; for profiling its step).
    pub uniform: bool,
    /// Whether every step stores every site's velocity (false: none, as a run's steps
    /// between samples store only the rows of the capsule's stencils).
    pub velocity_field: bool,
}

/// The seed's lattice against a uniform fine one on the same box, carrying the imposed
/// shear (Xi = 1, peak speed 0.05 at the box faces; TRT, f64, Zou-He faces): site
/// updates and wall time per fine step (= per unit of physical time), and the largest
/// deviation from the analytic field in the fine block's region and outside it. Both
/// blocks and the uniform lattice take the same memory pattern: in place (AA) where the
/// vector kernel runs, as the scenarios do, unless `pattern` says otherwise.
pub fn two_level(o: &TwoLevelBench) -> Result<String, CommandError> {
    use capflow_lbm::{InPlaceBlock, UniformSolver};
    let vector = capflow_lbm::isa::has_avx2();
    match o
        .pattern
        .unwrap_or(if vector { Pattern::Aa } else { Pattern::Ab })
    {
        Pattern::Aa => two_level_on::<InPlaceBlock<f64>>(o, "one array in place", |g, c, b, f| {
            UniformSolver::new_in_place(g, c, b, f)
        }),
        Pattern::Ab => two_level_on::<UniformBlock<f64>>(o, "two arrays", |g, c, b, f| {
            UniformSolver::new(g, c, b, f)
        }),
    }
}

/// [`two_level`] with both blocks (and the uniform lattice) of kind `B`, the uniform
/// lattice made by `uniform`.
fn two_level_on<B: capflow_lbm::twolevel::CoarseLattice + 'static>(
    o: &TwoLevelBench,
    pattern: &str,
    uniform: impl Fn(
        &capflow_core::GridSetup,
        Collision,
        capflow_lbm::AxisBoundary,
        Box<dyn capflow_core::FlowField>,
    ) -> capflow_lbm::UniformSolver<f64, B>,
) -> Result<String, CommandError> {
    use capflow_core::{FlowSpec, FluidSolver, GridSetup};
    if !(o.r0 >= 2.0 && o.box_r0 > 0.0 && o.fine_block > 0.0 && o.steps > 0 && o.repeat > 0) {
        return Err(CommandError::Input(
            "--r0 must be >= 2, --box, --fine-block > 0, --steps and --repeat >= 1".into(),
        ));
    }
    if !(o.tau > 0.5 && o.tau <= 3.0) {
        return Err(CommandError::Input("--tau must lie in (0.5, 3]".into()));
    }
    let pool = pool(o.threads)?;
    let n = (o.box_r0 * o.r0).round() as usize;
    let half = (n as f64 - 1.0) / 2.0;
    let s = 0.025 / half;
    let ctx = BuildContext {
        strain_rate: s,
        modulus: 1.0,
    };
    let bad = |e: capflow_core::CoreError| CommandError::Input(format!("two-level lattice: {e}"));
    let flow = || capflow_flows::PlanarFlowSpec { xi: 1.0 }.build(&ctx);
    let grid = GridSetup {
        dims: [n; 3],
        tau: o.tau,
        r0_cells: o.r0,
    };
    let spec = capflow_lbm::TwoLevelLbmSpec {
        collision: capflow_lbm::CollisionChoice::Trt,
        magic: 3.0 / 16.0,
        precision: capflow_lbm::Precision::F64,
        boundary: capflow_lbm::Faces::ZouHe,
        fine_block: o.fine_block,
        mass_correction: true,
        face_mass_correction: true,
    };
    let (nc, k) = spec.lattice(&grid).map_err(bad)?;
    let trt = Collision::Trt { magic: 3.0 / 16.0 };
    let mut two = capflow_lbm::TwoLevelSolver::<f64, B, B>::new(
        nc,
        k,
        o.tau,
        trt,
        capflow_lbm::AxisBoundary::Velocity,
        flow().map_err(bad)?,
    )
    .map_err(bad)?;
    let mut uni = if o.uniform {
        Some(uniform(
            &grid,
            trt,
            capflow_lbm::AxisBoundary::Velocity,
            flow().map_err(bad)?,
        ))
    } else {
        None
    };
    if !o.velocity_field {
        // the velocities only where stencils ask for them: none here
        two.set_velocity_demand(capflow_core::VelocityDemand::Stencils);
        if let Some(uni) = uni.as_mut() {
            uni.set_velocity_demand(capflow_core::VelocityDemand::Stencils);
        }
    }
    let exact = flow().map_err(bad)?;
    let time = |f: &mut dyn FluidSolver| -> Result<Vec<f64>, CommandError> {
        let mut times = Vec::with_capacity(o.repeat);
        pool.install(|| -> Result<(), CommandError> {
            for _ in 0..o.repeat {
                let t = Instant::now();
                for _ in 0..o.steps {
                    f.step().map_err(bad)?;
                }
                times.push(t.elapsed().as_secs_f64() / o.steps as f64);
            }
            Ok(())
        })?;
        Ok(times)
    };
    // the error after the warm-up
    let err_two_before = {
        pool.install(|| -> Result<(), CommandError> {
            for _ in 0..o.warmup {
                two.step().map_err(bad)?;
                if let Some(uni) = uni.as_mut() {
                    uni.step().map_err(bad)?;
                }
            }
            Ok(())
        })?;
        two.deviation_from(&*exact)
    };
    let err_uni = uni.as_ref().map(|uni| {
        let b = uni.block();
        let (c, kf) = ((n - 1) as f64 / 2.0, 2.0 * k[0] as f64 / 2.0);
        let (mut inside, mut outside): (f64, f64) = (0.0, 0.0);
        let t = b.steps() as f64;
        for z in 1..n - 1 {
            for y in 1..n - 1 {
                for x in 1..n - 1 {
                    let r = DVec3::new(x as f64 - c, y as f64 - c, z as f64 - c);
                    let d =
                        (DVec3::from_array(b.moments(x, y, z).1) - exact.velocity(r, t)).length();
                    if r.abs().max_element() < kf {
                        inside = inside.max(d);
                    } else {
                        outside = outside.max(d);
                    }
                }
            }
        }
        (inside, outside)
    });
    two.take_times();
    let t_two = median(time(&mut two)?);
    let parts = two.take_times();
    let t_uni = uni.as_mut().map(|u| time(u).map(median)).transpose()?;
    let m = 2 * k[0] + 1;
    let up_two = (m * m * m) as f64 + 0.5 * (nc[0] * nc[1] * nc[2]) as f64;
    let up_uni = (n * n * n) as f64;
    let peak = 0.05;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "seed box {} R0, R0 = {} fine cells, fine block {} R0; imposed shear Xi = 1, s = {s:.3e} per fine step, tau_f = {}, TRT, f64, {} threads; {}: {pattern}; velocities stored {}",
        o.box_r0,
        o.r0,
        o.fine_block,
        o.tau,
        pool.current_num_threads(),
        if o.uniform {
            "both blocks and the uniform lattice"
        } else {
            "both blocks (no uniform lattice: --no-uniform)"
        },
        if o.velocity_field {
            "at every site (--velocity-field)"
        } else {
            "nowhere (as a run's steps off its capsule's stencils; --velocity-field: everywhere)"
        }
    );
    if let (Some(t_uni), Some(err_uni)) = (t_uni, err_uni) {
        let _ = writeln!(
            out,
            "uniform fine  {n}^3: {:.3e} updates per fine step, {:.3} ms per fine step ({:.1} MLUPS); max |u - u0| / 0.05: block region {:.3e}, outside {:.3e}",
            up_uni,
            t_uni * 1e3,
            up_uni / t_uni * 1e-6,
            err_uni.0 / peak,
            err_uni.1 / peak
        );
    }
    let _ = writeln!(
        out,
        "two-level     {m}^3 fine + {}^3 coarse: {:.3e} updates per fine step, {:.3} ms per fine step ({:.1} MLUPS); block {:.3e}, outside {:.3e}",
        nc[0],
        up_two,
        t_two * 1e3,
        up_two / t_two * 1e-6,
        err_two_before.0 / peak,
        err_two_before.1 / peak
    );
    let ratio = t_uni.map_or("not timed (--no-uniform)".to_string(), |t| {
        format!("{:.2}", t / t_two)
    });
    let _ = writeln!(
        out,
        "updates ratio {:.2}, wall-time ratio {ratio} (errors after {} fine steps, strain 2 s t = {:.2}; times: medians of {} repetitions of {} steps)",
        up_uni / up_two,
        o.warmup,
        2.0 * s * o.warmup as f64,
        o.repeat,
        o.steps
    );
    // the two-level step by part, per fine step over every timed repetition
    let per = |t: f64| t / parts.steps.max(1) as f64;
    let coarse_updates = 0.5 * (nc[0] * nc[1] * nc[2]) as f64;
    let fine_updates = (m * m * m) as f64;
    let _ = writeln!(
        out,
        "two-level step by part (ms per fine step, share, rate):"
    );
    for (name, t, updates) in [
        ("coarse block", parts.coarse, Some(coarse_updates)),
        ("fine block", parts.fine, Some(fine_updates)),
        ("interface (faces, surface)", parts.interface, None),
        ("restriction", parts.restrict, None),
        ("mass bookkeeping", parts.mass, None),
    ] {
        let rate = updates.map_or(String::new(), |u| {
            format!("  {:.1} MLUPS", u / per(t) * 1e-6)
        });
        let _ = writeln!(
            out,
            "  {name:<28} {:>8.3} ms  {:>5.1} %{rate}",
            per(t) * 1e3,
            100.0 * t / parts.total()
        );
    }
    if let Some(t_uni) = t_uni {
        let _ = writeln!(out, "SPEEDUP {:.2}", t_uni / t_two);
    }
    Ok(out)
}

/// Options of `capflow bench coupled`.
#[derive(Clone, Debug)]
pub struct CoupledBench {
    /// The scenario (one case).
    pub scenario: std::path::PathBuf,
    /// Coupled steps per repetition.
    pub steps: u64,
    /// Steps before the timing starts (the capsule's first deformation).
    pub warmup: u64,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Repetitions; the median of each stage is reported.
    pub repeat: usize,
}

/// A stage of [`capflow_engine::StageTimes`], as a field reader.
type Stage = fn(&capflow_engine::StageTimes) -> f64;

/// `run` stepped `warmup` steps, then `repeat` times `steps` steps with each stage
/// timed, on `pool`: a function giving the median over the repetitions of a stage's
/// time per step.
fn stage_medians(
    run: &mut capflow_driver::Run,
    pool: &rayon::ThreadPool,
    warmup: u64,
    steps: u64,
    repeat: usize,
) -> Result<impl Fn(Stage) -> f64, capflow_driver::Error> {
    let reps = pool.install(
        || -> Result<Vec<capflow_engine::StageTimes>, capflow_driver::Error> {
            run.step_timed(warmup)?;
            (0..repeat).map(|_| run.step_timed(steps)).collect()
        },
    )?;
    Ok(move |f: Stage| median(reps.iter().map(|t| f(t) / t.steps.max(1) as f64).collect()))
}

/// The coupled step of a scenario's run by stage (`capflow_engine::StageTimes`):
/// membrane forces, stencils, spreading, the fluid step, interpolation with the
/// advection; per step, medians of `repeat` repetitions of `steps` steps after
/// `warmup` steps of the run. The last line is `MEMBRANE_COUPLING_SHARE <percent>`
/// (everything but the fluid step, of the whole step).
pub fn coupled(o: &CoupledBench) -> Result<String, CommandError> {
    if o.steps == 0 || o.repeat == 0 {
        return Err(CommandError::Input(
            "--steps and --repeat must be >= 1".into(),
        ));
    }
    let text = std::fs::read_to_string(&o.scenario)
        .map_err(|e| CommandError::Input(format!("{}: {e}", o.scenario.display())))?;
    let mut run = capflow_driver::Run::from_text(&o.scenario, &text)?;
    let need = o.warmup + o.steps * o.repeat as u64;
    if need > run.case().steps {
        return Err(CommandError::Input(format!(
            "{}: the run has {} steps, the benchmark needs {need} (--warmup + --steps x --repeat); lower them or raise run.t_end",
            o.scenario.display(),
            run.case().steps
        )));
    }
    let pool = pool(o.threads)?;
    let per = stage_medians(&mut run, &pool, o.warmup, o.steps, o.repeat)?;
    let case = run.case();
    let stages: [(&str, f64); 5] = [
        ("membrane forces", per(|t| t.membrane)),
        ("stencils", per(|t| t.stencils)),
        ("clear + spread (Eq. 22)", per(|t| t.spread)),
        ("fluid step", per(|t| t.fluid)),
        ("interpolate + advect (Eq. 25)", per(|t| t.interpolate)),
    ];
    let total = per(|t| t.total());
    let mut out = String::new();
    let _ = writeln!(
        out,
        "coupled: {} ({}, {:.2} M sites), {} nodes, {:.3} M site updates per step, {} thread(s); {} steps x {} repetitions after {} steps",
        run.name(),
        case.fluid_tag,
        case.sites() as f64 * 1e-6,
        run.simulation().capsule.positions.len(),
        case.updates_per_step() * 1e-6,
        pool.current_num_threads(),
        o.steps,
        o.repeat,
        o.warmup
    );
    for (name, t) in stages {
        let _ = writeln!(
            out,
            "  {name:<30} {:>9.3} ms per step  {:>5.1} %",
            t * 1e3,
            100.0 * t / total
        );
    }
    let fluid = stages[3].1;
    let _ = writeln!(
        out,
        "  {:<30} {:>9.3} ms per step  (fluid {:.1} MLUPS, whole step {:.1} MLUPS)",
        "whole step",
        total * 1e3,
        case.updates_per_step() / fluid * 1e-6,
        case.updates_per_step() / total * 1e-6
    );
    let _ = writeln!(
        out,
        "MEMBRANE_COUPLING_SHARE {:.1}",
        100.0 * (total - fluid) / total
    );
    Ok(out)
}

/// Options of `capflow bench plugins`.
#[derive(Clone, Debug)]
pub struct PluginsBench {
    /// The scenario every plugin is swapped into (one case).
    pub scenario: std::path::PathBuf,
    /// Coupled steps per repetition.
    pub steps: u64,
    /// Steps before the timing starts.
    pub warmup: u64,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Repetitions; the median of each stage is reported.
    pub repeat: usize,
}

/// Where a family's spec sits in a scenario (the dotted path `--set` and sweeps use).
pub fn family_key(f: capflow_core::Family) -> &'static str {
    use capflow_core::Family;
    match f {
        Family::Flow => "flow",
        Family::Law => "capsule.law",
        Family::Bending => "capsule.bending",
        Family::Kernel => "simulation.kernel",
        Family::Fluid => "simulation.fluid",
    }
}

/// Every registered plugin's cost on the same task: the scenario's coupled step with
/// that plugin's documented example put in its family's place (`capsule.law`,
/// `capsule.bending`, `simulation.kernel`, `simulation.fluid`, `flow`), by stage as in
/// [`coupled`]: the membrane's forces (laws and bending: per element), the coupling
/// (stencils, spreading, interpolation with advection: per node), the fluid step
/// (MLUPS) and the whole step. A plugin registered later is measured without editing
/// a list; one whose example the scenario cannot take (e.g. a narrow kernel over its
/// membrane-number limit) is reported as skipped with the reason.
pub fn plugins(o: &PluginsBench) -> Result<String, CommandError> {
    use capflow_scenario::overrides::{apply, Setting};
    if o.steps == 0 || o.repeat == 0 {
        return Err(CommandError::Input(
            "--steps and --repeat must be >= 1".into(),
        ));
    }
    let base = std::fs::read_to_string(&o.scenario)
        .map_err(|e| CommandError::Input(format!("{}: {e}", o.scenario.display())))?;
    // the base itself must run, so that a skipped plugin is the plugin's doing
    capflow_driver::Run::from_text(&o.scenario, &base)?;
    let pool = pool(o.threads)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "plugins on {} ({} thread(s), {} steps x {} repetitions after {}; ms per coupled step, medians)",
        o.scenario.display(),
        pool.current_num_threads(),
        o.steps,
        o.repeat,
        o.warmup
    );
    let _ = writeln!(
        out,
        "{:<8} {:<14} {:>10} {:>12} {:>10} {:>12} {:>10} {:>9} {:>10}",
        "family", "tag", "membrane", "ns/element", "coupling", "ns/node", "fluid", "MLUPS", "step"
    );
    let mut descriptors = capflow_core::plugin::registry();
    descriptors.sort_by_key(|d| (d.family, d.tag));
    for d in descriptors {
        let key = family_key(d.family);
        let setting = Setting::parse(&format!("{key}={}", d.example))
            .map_err(|e| CommandError::Failed(format!("plugin {}: {e}", d.tag)))?;
        let measured = (|| -> Result<_, String> {
            let text = apply(&o.scenario, &base, &[setting]).map_err(|e| e.to_string())?;
            let mut run =
                capflow_driver::Run::from_text(&o.scenario, &text).map_err(|e| e.to_string())?;
            let need = o.warmup + o.steps * o.repeat as u64;
            if need > run.case().steps {
                return Err(format!(
                    "the run has {} steps, {need} needed",
                    run.case().steps
                ));
            }
            let per = stage_medians(&mut run, &pool, o.warmup, o.steps, o.repeat)
                .map_err(|e| e.to_string())?;
            let sim = run.simulation();
            Ok((
                per(|t| t.membrane),
                per(|t| t.stencils + t.spread + t.interpolate),
                per(|t| t.fluid),
                per(|t| t.total()),
                sim.capsule.triangles().len() as f64,
                sim.capsule.positions.len() as f64,
                run.case().updates_per_step(),
            ))
        })();
        match measured {
            Ok((membrane, coupling, fluid, total, elements, nodes, updates)) => {
                let _ = writeln!(
                    out,
                    "{:<8} {:<14} {:>10.3} {:>12.1} {:>10.3} {:>12.1} {:>10.3} {:>9.1} {:>10.3}",
                    d.family.name(),
                    d.tag,
                    membrane * 1e3,
                    membrane / elements * 1e9,
                    coupling * 1e3,
                    coupling / nodes * 1e9,
                    fluid * 1e3,
                    updates / fluid * 1e-6,
                    total * 1e3
                );
            }
            Err(why) => {
                let _ = writeln!(out, "{:<8} {:<14} skipped: {why}", d.family.name(), d.tag);
            }
        }
    }
    let _ = writeln!(
        out,
        "(a family's own stage is the column to compare: membrane for laws and bending, coupling for kernels, fluid for fluid solvers; flows change the physics, so compare their whole steps only loosely)"
    );
    Ok(out)
}

/// Options of `capflow bench kernel-limit`.
#[derive(Clone, Debug)]
pub struct KernelLimitBench {
    /// The kernel: a tag or an inline spec.
    pub kernel: String,
    /// Steps a run must survive to count as stable.
    pub steps: u64,
    /// Membrane mesh subdivision level (3: 512 elements).
    pub mesh: u32,
    /// Geometric bisections between the last stable and the first unstable number.
    pub refine: u32,
}

/// Whether a spherical neo-Hookean capsule at membrane number `number` survives
/// `steps` steps with `kernel`; `Some(step)` where it fails. The set-up of
/// docs/capsule.md's measurement: R0 = 4 at the centre of a 24^3 box with Zou-He
/// faces carrying simple shear, TRT 3/16, tau = 1, 2s = 2.08e-3 per step.
fn unstable_after(
    kernel: &dyn capflow_core::KernelSpec,
    number: f64,
    steps: u64,
    mesh: u32,
) -> Result<Option<u64>, CommandError> {
    use capflow_core::{FlowSpec, FluidSpec, GridSetup};
    let (tau, s, r0) = (1.0, 1.0416666666666667e-3, 4.0);
    let mu = (tau - 0.5) / 3.0;
    let ctx = BuildContext {
        strain_rate: s,
        modulus: number * mu,
    };
    let failed = |e: capflow_core::CoreError| CommandError::Failed(e.to_string());
    let flow = capflow_flows::PlanarFlowSpec { xi: 1.0 }
        .build(&ctx)
        .map_err(failed)?;
    let grid = GridSetup {
        dims: [24, 24, 24],
        tau,
        r0_cells: r0,
    };
    let fluid = capflow_lbm::UniformLbmSpec {
        collision: capflow_lbm::CollisionChoice::Trt,
        magic: 3.0 / 16.0,
        precision: capflow_lbm::Precision::F64,
        boundary: capflow_lbm::Faces::ZouHe,
        face_mass_correction: true,
    }
    .build(&ctx, &grid, flow)
    .map_err(failed)?;
    let law = capflow_laws::NeoHookeanSpec {}
        .build(&ctx)
        .map_err(failed)?;
    let capsule = capflow_engine::Capsule::new(Mesh::capsule(mesh, r0, 1.0, 1.0, 0.0), law);
    let mut sim =
        capflow_engine::Simulation::new(fluid, kernel.build(&ctx).map_err(failed)?, capsule);
    for _ in 0..steps {
        if sim.step().is_err() {
            return Ok(Some(sim.steps));
        }
    }
    Ok(None)
}

/// A kernel's measured membrane-number bracket ([`kernel_limit`]).
#[derive(Clone, Debug)]
pub struct KernelLimit {
    /// The kernel's declared `membrane_number_limit`.
    pub declared: f64,
    /// The largest number that survived (None: even 1/16 failed).
    pub stable: Option<f64>,
    /// The smallest number that failed (None: stable up to 4096).
    pub unstable: Option<f64>,
    /// One line per probe.
    pub probes: Vec<String>,
}

/// Measure the bracket of the kernel `spec` (a tag or an inline spec): the membrane
/// number doubled from 1/16 until the capsule leaves the grid within `o.steps` steps,
/// then `o.refine` geometric bisections.
pub fn measure_kernel_limit(o: &KernelLimitBench) -> Result<KernelLimit, CommandError> {
    if o.steps == 0 || !(1..=6).contains(&o.mesh) {
        return Err(CommandError::Input(
            "bench kernel-limit: --steps must be >= 1 and --mesh 1 to 6".into(),
        ));
    }
    let _ = crate::builtin_plugin_types();
    let example = capflow_core::plugin::registry()
        .into_iter()
        .find(|d| d.tag == o.kernel && d.family == capflow_core::plugin::Family::Kernel)
        .map(|d| d.example);
    let kernel: Box<dyn capflow_core::KernelSpec> = inline_spec("--kernel", &o.kernel, example)?;
    let declared = kernel
        .build(&BuildContext::default())
        .map_err(|e| CommandError::Input(format!("--kernel {}: {e}", o.kernel)))?
        .properties()
        .membrane_number_limit;
    let mut probes = Vec::new();
    let mut probe = |n: f64| -> Result<bool, CommandError> {
        let r = unstable_after(kernel.as_ref(), n, o.steps, o.mesh)?;
        probes.push(format!(
            "  membrane number {n:10.4}: {}",
            r.map_or("stable".to_string(), |k| format!("unstable at step {k}"))
        ));
        Ok(r.is_none())
    };
    let (mut stable, mut unstable) = (None, None);
    let mut n = 1.0 / 16.0;
    while n <= 4096.0 {
        if probe(n)? {
            stable = Some(n);
            n *= 2.0;
        } else {
            unstable = Some(n);
            break;
        }
    }
    if let (Some(a), Some(b)) = (&mut stable, &mut unstable) {
        for _ in 0..o.refine {
            let m = (*a * *b).sqrt();
            if probe(m)? {
                *a = m;
            } else {
                *b = m;
            }
        }
    }
    Ok(KernelLimit {
        declared,
        stable,
        unstable,
        probes,
    })
}

/// `capflow bench kernel-limit`: a kernel's membrane-number limit measured the way
/// docs/capsule.md did by hand ([`measure_kernel_limit`]); the accepted limit is half
/// the largest stable number, set against the kernel's declared
/// `membrane_number_limit`. Last line `MEMBRANE_NUMBER_LIMIT <accepted>`.
pub fn kernel_limit(o: &KernelLimitBench) -> Result<String, CommandError> {
    let m = measure_kernel_limit(o)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "kernel {}: spherical neo-Hookean capsule, R0 = 4, 24^3 box, simple shear, tau = 1, 2s = 2.08e-3 per step, mesh level {}; stable = {} steps survived",
        o.kernel, o.mesh, o.steps
    );
    for p in &m.probes {
        let _ = writeln!(out, "{p}");
    }
    let (Some(a), Some(b)) = (m.stable, m.unstable) else {
        let _ = writeln!(
            out,
            "no bracket: {}",
            if m.stable.is_none() {
                "unstable already at 1/16"
            } else {
                "stable up to 4096"
            }
        );
        return Ok(out);
    };
    let accepted = 0.5 * a;
    let declared = m.declared;
    let _ = writeln!(
        out,
        "largest stable {a:.4}, smallest unstable {b:.4}: accepted limit {accepted:.4} (half the largest stable); the kernel declares {declared}{}",
        if declared >= b {
            " - AT OR ABOVE the measured onset: lower it"
        } else if declared > accepted {
            " (between the accepted limit and the onset)"
        } else {
            ""
        }
    );
    let _ = writeln!(out, "MEMBRANE_NUMBER_LIMIT {accepted:.4}");
    Ok(out)
}
