//! # capflow-engine
//!
//! The time loop that couples a fluid solver, a membrane and a delta kernel by the
//! immersed-boundary method (seed section 2.2.3; docs/capsule.md, "One time step"):
//!
//! 1. membrane forces from the node positions (finite elements + law, Eq. 13-15, plus
//!    the bending model's if the capsule has one), and
//!    each node's kernel stencil (computed once, used by stages 2 and 4);
//! 2. spread them to the fluid's grid with the kernel (body-force density, Eq. 22);
//! 3. fluid step with forcing (Eq. 26);
//! 4. interpolate the half-force-corrected velocity at the nodes (Eq. 25, 27);
//! 5. advect the nodes through the step's velocity field: by Heun's predictor-corrector
//!    (default; X* = X + dt u(X), X <- X + dt (u(X) + u(X*)) / 2, a second stencil and
//!    interpolation at X*) or by the seed's explicit Euler X <- X + dt u (Eq. 21), which
//!    leaks volume in rotating flows ([`capflow_core::advection`]).
//!
//! Every piece is deterministic (ordered spreading, fixed-order membrane assembly,
//! plane-parallel fluid update), so a run does not depend on the thread count.
//! [`Simulation::checkpoint`] and [`Simulation::restore`] save and restore the state
//! bit for bit. [`observe`] samples the seed's shape measures in time and [`regime`]
//! labels the run from theta(T); capflow-driver (`capflow run`) adds the scenario
//! mapping, the output files and the checkpoint schedule.
#![warn(missing_docs)]

pub mod capsule;
pub mod observe;
pub mod regime;

pub use capsule::Capsule;
pub use observe::{Observer, Sample};

use capflow_core::glam::DVec3;
use capflow_core::{Advection, CoreError, DeltaKernel, FluidSolver, HeunReads};
use capflow_membrane::Parallelism;

/// Errors of a coupled run.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// The fluid solver failed.
    #[error("fluid step: {0}")]
    Fluid(#[from] CoreError),
    /// The membrane left the fluid grid or its nodes stopped being finite.
    #[error("at step {step}: node {node} is {what}; the run is unstable (reduce the time step or the capillary number's stiffness, or enlarge the fine block)")]
    Unstable {
        /// Step number.
        step: u64,
        /// Offending node.
        node: usize,
        /// What happened to it.
        what: &'static str,
    },
}

/// Wall time (seconds) of each stage of [`Simulation::step`], summed over the steps
/// that [`Simulation::step_timed`] took.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Stage 1: the membrane's forces (and bending).
    pub membrane: f64,
    /// The nodes' kernel stencils.
    pub stencils: f64,
    /// Stage 2: clearing the body force and spreading the nodes' forces (Eq. 22).
    pub spread: f64,
    /// Stage 3: the fluid step.
    pub fluid: f64,
    /// Stages 4 and 5: interpolation at the nodes (Eq. 25) and their advection (the
    /// predictor's interpolation included).
    pub interpolate: f64,
    /// Steps timed.
    pub steps: u64,
}

impl StageTimes {
    /// All stages together.
    pub fn total(&self) -> f64 {
        self.membrane + self.stencils + self.spread + self.fluid + self.interpolate
    }
}

/// A coupled fluid-membrane simulation.
pub struct Simulation {
    /// The fluid.
    pub fluid: Box<dyn FluidSolver>,
    /// The delta kernel used for spreading and interpolation.
    pub kernel: Box<dyn DeltaKernel>,
    /// The capsule.
    pub capsule: Capsule,
    /// Steps taken.
    pub steps: u64,
    /// Parallelism of the membrane force evaluation.
    pub parallelism: Parallelism,
    /// How the nodes are advected (stage 5).
    pub advection: Advection,
    /// Heun's predicted positions and their velocities (reused allocations).
    predicted: Vec<DVec3>,
    predicted_velocities: Vec<DVec3>,
}

impl Simulation {
    /// Couple `capsule` to `fluid` through `kernel` (nodes advected by
    /// [`Advection::Heun`]; set [`Simulation::advection`] for another scheme).
    pub fn new(
        fluid: Box<dyn FluidSolver>,
        kernel: Box<dyn DeltaKernel>,
        capsule: Capsule,
    ) -> Self {
        Self {
            fluid,
            kernel,
            capsule,
            steps: 0,
            parallelism: Parallelism::Rayon,
            advection: Advection::default(),
            predicted: Vec::new(),
            predicted_velocities: Vec::new(),
        }
    }

    /// One coupled time step (the five stages of the crate docs).
    pub fn step(&mut self) -> Result<(), EngineError> {
        self.step_inner(None)
    }

    /// [`Simulation::step`] with the wall time of each stage added to `times` (the
    /// same step, bit for bit: only clocks are read between the stages).
    pub fn step_timed(&mut self, times: &mut StageTimes) -> Result<(), EngineError> {
        self.step_inner(Some(times))
    }

    fn step_inner(&mut self, mut times: Option<&mut StageTimes>) -> Result<(), EngineError> {
        let mut last = std::time::Instant::now();
        // add the time since the last mark to one stage (with timing on)
        let mut mark = |times: &mut Option<&mut StageTimes>,
                        stage: fn(&mut StageTimes) -> &mut f64| {
            if let Some(t) = times.as_deref_mut() {
                let now = std::time::Instant::now();
                *stage(t) += (now - last).as_secs_f64();
                last = now;
            }
        };
        let c = &mut self.capsule;
        c.start_positions.clone_from(&c.positions);
        c.membrane
            .forces(&*c.law, &c.positions, &mut c.forces, self.parallelism);
        if let Some(b) = &mut c.bending {
            b.add_forces(&c.positions, &mut c.forces);
        }
        mark(&mut times, |t| &mut t.membrane);
        // The nodes as this step's coupling points (a grid solver's stencils, shared
        // by spreading and interpolation).
        self.fluid.couple(&*self.kernel, &c.positions);
        mark(&mut times, |t| &mut t.stencils);
        self.fluid.clear_forces();
        self.fluid.spread_coupled(&c.forces);
        mark(&mut times, |t| &mut t.spread);
        self.fluid.step()?;
        mark(&mut times, |t| &mut t.fluid);
        let dt = self.fluid.dt();
        let g = self.fluid.geometry();
        let hi = g.far_corner();
        self.steps += 1;
        let step = self.steps;
        let check = |k: usize, x: DVec3| -> Result<(), EngineError> {
            if !x.is_finite() {
                return Err(EngineError::Unstable {
                    step,
                    node: k,
                    what: "not finite",
                });
            }
            if x.cmplt(g.origin).any() || x.cmpgt(hi).any() {
                return Err(EngineError::Unstable {
                    step,
                    node: k,
                    what: "outside the fluid grid",
                });
            }
            Ok(())
        };
        match self.advection {
            Advection::Euler => {
                self.fluid.interpolate_coupled(&mut c.velocities);
                for (k, (x, u)) in c.positions.iter_mut().zip(&c.velocities).enumerate() {
                    *x += dt * *u;
                    check(k, *x)?;
                }
            }
            Advection::Heun => {
                // U(X), X* and U(X*) in one call (a grid solver's one pass); the
                // predictor's stencils are used once, computed on the fly
                let n = c.positions.len();
                self.predicted.resize(n, DVec3::ZERO);
                self.predicted_velocities.resize(n, DVec3::ZERO);
                self.fluid.interpolate_heun(
                    &*self.kernel,
                    &c.positions,
                    dt,
                    HeunReads {
                        velocities: &mut c.velocities,
                        predicted: &mut self.predicted,
                        predicted_velocities: &mut self.predicted_velocities,
                    },
                );
                for (k, p) in self.predicted.iter().enumerate() {
                    check(k, *p)?;
                }
                let half = 0.5 * dt;
                for (k, (x, (u, v))) in c
                    .positions
                    .iter_mut()
                    .zip(c.velocities.iter().zip(&self.predicted_velocities))
                    .enumerate()
                {
                    *x += half * (*u + *v);
                    check(k, *x)?;
                }
            }
        }
        mark(&mut times, |t| &mut t.interpolate);
        if let Some(t) = times {
            t.steps += 1;
        }
        Ok(())
    }
}

/// First bytes of a simulation state written by [`Simulation::checkpoint`].
const STATE_MAGIC: &[u8; 8] = b"CFSIM01\n";

impl Simulation {
    /// Write the complete state (step count, node positions, the fluid's state) so
    /// that [`Simulation::restore`] continues bit for bit. Forces and node velocities
    /// are recomputed by the next step and are not stored.
    pub fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        out.write_all(STATE_MAGIC)?;
        out.write_all(&self.steps.to_le_bytes())?;
        let p = &self.capsule.positions;
        out.write_all(&(p.len() as u64).to_le_bytes())?;
        for x in p {
            for v in x.to_array() {
                out.write_all(&v.to_bits().to_le_bytes())?;
            }
        }
        self.fluid.checkpoint(out)
    }

    /// Restore a state written by [`Simulation::checkpoint`] into a simulation built
    /// from the same scenario.
    pub fn restore(&mut self, input: &mut dyn std::io::Read) -> std::io::Result<()> {
        use std::io::{Error, ErrorKind};
        let mut magic = [0u8; 8];
        input.read_exact(&mut magic)?;
        if &magic != STATE_MAGIC {
            return Err(Error::new(
                ErrorKind::InvalidData,
                "not a capflow simulation state",
            ));
        }
        let mut b = [0u8; 8];
        let mut u64_ = |input: &mut dyn std::io::Read| -> std::io::Result<u64> {
            input.read_exact(&mut b)?;
            Ok(u64::from_le_bytes(b))
        };
        let steps = u64_(input)?;
        let n = u64_(input)? as usize;
        if n != self.capsule.positions.len() {
            return Err(Error::new(
                ErrorKind::InvalidData,
                format!(
                    "the state has {n} membrane nodes, the scenario's mesh {}",
                    self.capsule.positions.len()
                ),
            ));
        }
        let mut positions = Vec::with_capacity(n);
        for _ in 0..n {
            let mut x = [0.0; 3];
            for v in &mut x {
                *v = f64::from_bits(u64_(input)?);
            }
            positions.push(DVec3::from_array(x));
        }
        self.fluid.restore(input)?;
        self.capsule.start_positions.clone_from(&positions);
        self.capsule.positions = positions;
        self.steps = steps;
        Ok(())
    }
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("steps", &self.steps)
            .field("capsule", &self.capsule)
            .finish()
    }
}
