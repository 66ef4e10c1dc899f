//! The `capflow` command line.
//!
//! Exit codes: 0 on success, 2 on bad input or usage, 1 on a failure during the
//! computation (or while writing results).

use capflow::bench::{self, LbmBench, MembraneBench, TwoLevelBench};
use capflow::commands::{self, CommandError, TheoryOptions};
use capflow::run::{self, RunOptions};
use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Elastic capsules in general planar flows: full simulation and reduced-order theory.
#[derive(Parser, Debug)]
#[command(name = "capflow", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the registered plugins, or print one plugin's documentation and example.
    Plugins {
        /// A plugin tag, e.g. `planar`.
        tag: Option<String>,
    },
    /// Validate a scenario file and print the derived quantities, without running.
    Check {
        /// The scenario file (TOML).
        file: PathBuf,
        /// Change a key of the file: PATH=VALUE, a dotted path and a TOML value (e.g.
        /// `--set simulation.r0_cells=12`); repeatable.
        #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_setting)]
        set: Vec<capflow::scenario::overrides::Setting>,
    },
    /// Run the reduced-order model (seed Eq. 11, 34, 36-40) on a scenario or its sweep.
    Theory {
        /// The scenario file (TOML).
        file: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Change a key of the file: PATH=VALUE, a dotted path and a TOML value (e.g.
        /// `--set simulation.r0_cells=12`); repeatable. The changed scenario is written
        /// to DIR/input.toml (beside the outputs) and run from there.
        #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_setting)]
        set: Vec<capflow::scenario::overrides::Setting>,
        /// Worker threads for sweeps (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Run the full capsule simulation of a scenario (fluid + membrane + kernel).
    Run {
        /// The scenario file (TOML); not with --resume.
        #[arg(required_unless_present = "resume")]
        file: Option<PathBuf>,
        /// Output directory (created if missing).
        #[arg(long, required_unless_present = "resume")]
        out: Option<PathBuf>,
        /// Continue the run whose checkpoint is in this output directory.
        #[arg(long, conflicts_with_all = ["file", "out"])]
        resume: Option<PathBuf>,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// For a sweep: run only the cases k with k mod N = I - 1 (I/N, 1 <= I <= N),
        /// into DIR/case_NNN and DIR/runs.shard-I-of-N.csv; `capflow merge` joins the
        /// shards. With --resume: continue that shard.
        #[arg(long, value_parser = parse_shard)]
        shard: Option<capflow::driver::Shard>,
        /// Change a key of the file: PATH=VALUE, a dotted path and a TOML value (e.g.
        /// `--set simulation.r0_cells=12`); repeatable; not with --resume. The changed
        /// scenario is written to DIR/input.toml and run from there.
        #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_setting, conflicts_with = "resume")]
        set: Vec<capflow::scenario::overrides::Setting>,
        /// For a sweep: run N cases at once, the threads shared among them (default:
        /// one per thread where every case is small, else one after the other).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
        cases_at_once: Option<u64>,
    },
    /// Run a `[study]`: its numerical choices as complete runs, scored for speed against
    /// error (study.csv, study.md, study.png).
    Study {
        /// The scenario file with a [study] table.
        file: PathBuf,
        /// Output directory (created if missing); run again to continue it.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Run only this shard of the choices (as for a sweep).
        #[arg(long, value_parser = parse_shard)]
        shard: Option<capflow::driver::Shard>,
    },
    /// Plot the time series of several runs on one figure, labelled by what differs
    /// between their scenarios.
    Overlay {
        /// The run directories (each with scenario.toml and timeseries.csv).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The figure to write (PNG).
        #[arg(long)]
        out: PathBuf,
        /// Columns of timeseries.csv, one panel each (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "D_xy,theta")]
        columns: Vec<String>,
    },
    /// Join the shards of a sweep (`run --shard I/N`) into one runs.csv.
    Merge {
        /// The shards' directories (one directory may hold several shards).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory for runs.csv and scenario.toml (may be one of the shards').
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the simulation and the reduced-order theory on one scenario; plot both.
    Compare {
        /// The scenario file (TOML).
        file: PathBuf,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Change a key of the file: PATH=VALUE, a dotted path and a TOML value (e.g.
        /// `--set simulation.r0_cells=12`); repeatable. The changed scenario is written
        /// to DIR/input.toml (beside the outputs) and run from there.
        #[arg(long = "set", value_name = "PATH=VALUE", value_parser = parse_setting)]
        set: Vec<capflow::scenario::overrides::Setting>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Measure throughput (medians of repetitions): `bench lbm`, `bench two-level`,
    /// `bench membrane`.
    Bench {
        #[command(subcommand)]
        target: BenchTarget,
    },
}

#[derive(Subcommand, Debug)]
enum BenchTarget {
    /// Whole fluid steps of an N^3 box (periodic or Zou-He faces); the last line is
    /// `MLUPS <median>`.
    Lbm {
        /// Box side (sites).
        #[arg(long, default_value_t = 64)]
        n: usize,
        /// Steps per repetition.
        #[arg(long, default_value_t = 20)]
        steps: usize,
        /// Population storage: f64, or f32 (f_i - w_i in single precision).
        #[arg(long, value_enum, default_value_t = bench::BenchPrecision::F64)]
        precision: bench::BenchPrecision,
        /// Collision: bgk or trt.
        #[arg(long, value_enum, default_value_t = bench::BenchCollision::Bgk)]
        collision: bench::BenchCollision,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Repetitions (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// How the step sweeps the block: simd (fused, the widest vector build the CPU
        /// has: AVX-512 or AVX2), fused (portable), or passes (one pass over a row per
        /// quantity, the reference). `--kernel` is an older name for it.
        #[arg(long, alias = "kernel", value_enum, default_value_t = bench::BenchSweep::Simd)]
        sweep: bench::BenchSweep,
        /// Faces: periodic, or zou-he (Zou-He faces on all six, driven by the planar
        /// flow of Eq. 3 with Xi = 1, as in a capsule run).
        #[arg(long, value_enum, default_value_t = bench::BenchFaces::Periodic)]
        faces: bench::BenchFaces,
        /// Memory pattern: ab (two arrays, pull; every boundary) or aa (one array in
        /// place, the AA pattern). Default: the faster for these faces on this CPU
        /// (aa where a vector build runs, ab otherwise); the report says which ran.
        #[arg(long, value_enum)]
        pattern: Option<bench::Pattern>,
        /// The widest instruction set the vector kernel may use: avx512, avx2 or
        /// portable (default: the widest this CPU has), to compare the builds.
        #[arg(long, value_enum)]
        isa: Option<bench::BenchIsa>,
        /// Store every site's velocity every step (what a run pays on the steps it
        /// samples or writes fluid slices); default: none, as a fluid step stores where
        /// nothing reads them.
        #[arg(long)]
        velocity_field: bool,
    },
    /// This machine's memory bandwidth (a STREAM-like probe: copy and in-place update of
    /// large arrays) and the D3Q19 roofline it implies for two arrays and for one in
    /// place; the last line is `ROOFLINE_MLUPS <two arrays, f64> <in place, f64>`.
    Memory {
        /// Size of each array (MiB); well beyond the last-level cache.
        #[arg(long, default_value_t = 256)]
        mib: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Repetitions (the median is reported).
        #[arg(long, default_value_t = 7)]
        repeat: usize,
    },
    /// The seed's two-level lattice against a uniform fine one on the same box: updates
    /// and wall time per fine step, and the error of the imposed flow in each; the last
    /// line is `SPEEDUP <wall-time ratio>`.
    TwoLevel {
        /// R0 in fine lattice spacings (the seed: 8 and 12).
        #[arg(long, default_value_t = 8.0)]
        r0: f64,
        /// Box side in R0.
        #[arg(long = "box", default_value_t = 10.0)]
        box_r0: f64,
        /// Fine-block side in R0.
        #[arg(long, default_value_t = 4.0)]
        fine_block: f64,
        /// Fine steps per repetition.
        #[arg(long, default_value_t = 100)]
        steps: usize,
        /// Fine steps before the error is read and the timing starts.
        #[arg(long, default_value_t = 1000)]
        warmup: usize,
        /// Fine relaxation time.
        #[arg(long, default_value_t = 1.0)]
        tau: f64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Repetitions (the median is reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Memory pattern of both blocks and of the uniform lattice they are compared
        /// with: ab (two arrays) or aa (one array in place). Default: what the
        /// scenarios run on this CPU (aa where the vector kernel runs); the report says
        /// which ran
        #[arg(long, value_enum)]
        pattern: Option<bench::Pattern>,
        /// Time the two-level lattice alone: no uniform lattice is built, warmed up or
        /// timed, and no SPEEDUP line is printed (for profiling the two-level step)
        #[arg(long)]
        no_uniform: bool,
        /// Store every site's velocity every step, in both lattices (what a run pays on
        /// the steps it samples or writes fluid slices); default: none, as a run's
        /// steps store them only on the rows of its capsule's stencils
        #[arg(long)]
        velocity_field: bool,
    },
    /// A scenario's coupled step by stage (membrane forces, stencils, spreading, the
    /// fluid step, interpolation and advection), per step; the last line is
    /// `MEMBRANE_COUPLING_SHARE <percent of the step outside the fluid step>`.
    Coupled {
        /// The scenario (one case, not a sweep).
        scenario: std::path::PathBuf,
        /// Coupled steps per repetition.
        #[arg(long, default_value_t = 50)]
        steps: u64,
        /// Steps of the run before the timing starts.
        #[arg(long, default_value_t = 20)]
        warmup: u64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Repetitions (the median of each stage is reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// Membrane force evaluation on the seed's mesh (8 * 4^n elements).
    Membrane {
        /// Subdivision level.
        #[arg(long, default_value_t = 5)]
        n: u32,
        /// Law plugin: a tag, or an inline spec such as '{ type = "skalak", C = 2.0 }'.
        #[arg(long, default_value = "neo_hookean")]
        law: String,
        /// Also time a bending plugin and print its cost per element beside the law's: a
        /// tag (built from the plugin's documented example, e.g. `dihedral`) or an inline
        /// spec such as '{ type = "dihedral", kb = 0.01 }'.
        #[arg(long)]
        bending: Option<String>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Evaluations per repetition.
        #[arg(long, default_value_t = 200)]
        evaluations: usize,
        /// Repetitions (the median is reported).
        #[arg(long, default_value_t = 7)]
        repeat: usize,
        /// Also time one step of an N^3 fluid block (as `capflow run` drives it) and
        /// print the membrane's share of it; 0 skips. The seed's fine block is 48.
        #[arg(long, default_value_t = 48)]
        fluid_n: usize,
    },
    /// A delta kernel's membrane-number limit, measured: the number E dt / (mu dx)
    /// raised until a small capsule in shear leaves the grid (docs/capsule.md), the
    /// accepted limit half the largest stable one, against the kernel's declared
    /// limit; the last line is `MEMBRANE_NUMBER_LIMIT <accepted>`.
    KernelLimit {
        /// Kernel plugin: a tag (its documented example) or an inline spec.
        #[arg(long, default_value = "cosine")]
        kernel: String,
        /// Steps a run must survive to count as stable.
        #[arg(long, default_value_t = 960)]
        steps: u64,
        /// Membrane mesh subdivision level (3: 512 elements).
        #[arg(long, default_value_t = 3)]
        mesh: u32,
        /// Geometric bisections between the last stable and the first unstable number.
        #[arg(long, default_value_t = 3)]
        refine: u32,
    },
    /// Every registered plugin's cost on one scenario's coupled step, its example
    /// put in its family's place; a plugin registered later is measured too.
    Plugins {
        /// The scenario (one case).
        scenario: PathBuf,
        /// Coupled steps per repetition.
        #[arg(long, default_value_t = 20)]
        steps: u64,
        /// Steps before the timing starts.
        #[arg(long, default_value_t = 10)]
        warmup: u64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Repetitions (medians are reported).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
}

fn parse_setting(s: &str) -> Result<capflow::scenario::overrides::Setting, String> {
    capflow::scenario::overrides::Setting::parse(s)
}

fn parse_shard(s: &str) -> Result<capflow::driver::Shard, String> {
    s.parse()
}

/// A file-size limit (`ulimit -f`, a quota) ends a process with SIGXFSZ by default, in
/// the middle of a write. Ignored, the write fails with EFBIG instead, and the run stops
/// with one line (exit code 1) and keeps its previous checkpoint (atomic writes).
#[cfg(unix)]
#[allow(unsafe_code)]
fn write_errors_not_signals() {
    // SAFETY: setting a signal's disposition to SIG_IGN at start-up, before any thread
    // exists, has no memory-safety requirements.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
}

#[cfg(not(unix))]
fn write_errors_not_signals() {}

fn main() -> ExitCode {
    write_errors_not_signals();
    // Keep the built-in plugin crates linked (their registrations live there).
    let _ = capflow::builtin_plugin_types();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}

fn print_report(report: &run::RunReport) {
    print!("{}", report.text);
    println!("wrote:");
    for f in &report.files {
        println!("  {}", f.display());
    }
}

fn run(cli: Cli) -> Result<(), CommandError> {
    match cli.command {
        Command::Plugins { tag } => print!("{}", commands::plugins(tag.as_deref())?),
        Command::Check { file, set } => {
            let (used, chosen) = commands::with_settings(&file, &set, None)?;
            let report = commands::check(&used);
            if used != file {
                let _ = std::fs::remove_file(&used);
            }
            if let Some(c) = chosen {
                println!("{}", c.describe());
            }
            print!("{}", report?)
        }
        Command::Theory {
            file,
            out,
            threads,
            set,
        } => {
            let (file, _) = commands::with_settings(&file, &set, Some(&out))?;
            let opts = TheoryOptions {
                threads,
                progress: std::io::stderr().is_terminal(),
            };
            let report = commands::theory(&file, &out, opts)?;
            println!("{}", report.text);
            println!("{} case(s) in {:.2} s; wrote:", report.cases, report.wall_s);
            for f in &report.files {
                println!("  {}", f.display());
            }
        }
        Command::Run {
            file,
            out,
            resume,
            threads,
            shard,
            set,
            cases_at_once,
        } => {
            let file = match (&file, &out) {
                (Some(f), Some(o)) => {
                    let (used, chosen) = commands::with_settings(f, &set, Some(o))?;
                    if let Some(c) = chosen {
                        eprintln!("{}", c.describe());
                    }
                    Some(used)
                }
                _ => file,
            };
            let opts = RunOptions {
                threads,
                progress: std::io::stderr().is_terminal(),
                shard,
                cases_at_once: cases_at_once.map(|n| n as usize),
                ..RunOptions::default()
            };
            let printed = match (resume, file, out) {
                (Some(dir), _, _) => run::resume_any(&dir, opts)?,
                (None, Some(f), Some(o)) => run::run_any(&f, &o, opts)?,
                _ => {
                    return Err(CommandError::Input(
                        "run: give FILE and --out DIR, or --resume DIR".into(),
                    ))
                }
            };
            print!("{}", printed.text);
            println!("wrote:");
            for f in &printed.files {
                println!("  {}", f.display());
            }
        }
        Command::Study {
            file,
            out,
            threads,
            shard,
        } => {
            let opts = RunOptions {
                threads,
                progress: std::io::stderr().is_terminal(),
                shard,
                ..RunOptions::default()
            };
            let r = run::study(&file, &out, opts)?;
            print!("{}", r.text);
            println!("wrote:");
            for f in &r.files {
                println!("  {}", f.display());
            }
        }
        Command::Overlay { dirs, out, columns } => {
            print!("{}", run::overlay(&dirs, &columns, &out)?)
        }
        Command::Merge { dirs, out } => {
            let r = run::merge(&dirs, &out)?;
            print!("{}", r.text);
            println!("wrote:");
            for f in &r.files {
                println!("  {}", f.display());
            }
        }
        Command::Compare {
            file,
            out,
            threads,
            set,
        } => {
            let (file, _) = commands::with_settings(&file, &set, Some(&out))?;
            let opts = RunOptions {
                threads,
                progress: std::io::stderr().is_terminal(),
                ..RunOptions::default()
            };
            let (report, _) = run::compare(&file, &out, opts)?;
            print_report(&report);
        }
        Command::Bench { target } => match target {
            BenchTarget::Lbm {
                n,
                steps,
                precision,
                collision,
                threads,
                repeat,
                sweep,
                faces,
                pattern,
                isa,
                velocity_field,
            } => {
                print!(
                    "{}",
                    bench::lbm(&LbmBench {
                        n,
                        steps,
                        precision,
                        collision,
                        threads,
                        repeat,
                        sweep,
                        faces,
                        pattern,
                        isa,
                        velocity_field,
                    })?
                )
            }
            BenchTarget::Memory {
                mib,
                threads,
                repeat,
            } => print!("{}", bench::memory(mib, threads, repeat)?),
            BenchTarget::Coupled {
                scenario,
                steps,
                warmup,
                threads,
                repeat,
            } => print!(
                "{}",
                bench::coupled(&bench::CoupledBench {
                    scenario,
                    steps,
                    warmup,
                    threads,
                    repeat,
                })?
            ),
            BenchTarget::Plugins {
                scenario,
                steps,
                warmup,
                threads,
                repeat,
            } => print!(
                "{}",
                bench::plugins(&bench::PluginsBench {
                    scenario,
                    steps,
                    warmup,
                    threads,
                    repeat,
                })?
            ),
            BenchTarget::TwoLevel {
                r0,
                box_r0,
                fine_block,
                steps,
                warmup,
                tau,
                threads,
                repeat,
                pattern,
                no_uniform,
                velocity_field,
            } => {
                print!(
                    "{}",
                    bench::two_level(&TwoLevelBench {
                        r0,
                        box_r0,
                        fine_block,
                        steps,
                        warmup,
                        tau,
                        threads,
                        repeat,
                        pattern,
                        uniform: !no_uniform,
                        velocity_field,
                    })?
                )
            }
            BenchTarget::KernelLimit {
                kernel,
                steps,
                mesh,
                refine,
            } => print!(
                "{}",
                bench::kernel_limit(&bench::KernelLimitBench {
                    kernel,
                    steps,
                    mesh,
                    refine
                })?
            ),
            BenchTarget::Membrane {
                n,
                law,
                bending,
                threads,
                evaluations,
                repeat,
                fluid_n,
            } => {
                print!(
                    "{}",
                    bench::membrane(&MembraneBench {
                        n,
                        law,
                        bending,
                        threads,
                        evaluations,
                        repeat,
                        fluid_n
                    })?
                )
            }
        },
    }
    Ok(())
}
