//! Solving one case of the model: trajectory, mean tumbling rate (Eq. 36-37), regime,
//! deformation period, and period averages of R, D_xy and the intrinsic viscosity.

use crate::error::TheoryError;
use crate::model::{state, Model};
use crate::ode::{integrate, Integrator};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;

/// The dynamical regime of the fixed-shape model.
///
/// Classified from the net rotations over the averaging window (no tunable threshold):
/// a regime whose angle stays bounded turns it by less than half a turn (pi) over any
/// window, while a rotating angle turns by its rate times the window.
/// - `SW`, swinging (tank-treading with an oscillating inclination): theta turns by
///   less than pi, phi by pi or more; the mean tumbling rate tends to 0;
/// - `TU`, tumbling: phi turns by less than pi, theta by pi or more; rate tends to 1;
/// - `IM`, intermittent: both turn by pi or more; 0 < rate < 1;
/// - `ST`, steady: both stay bounded (both angles locked; possible only when
///   |Xi|/2 < h3, e.g. near planar extension, never in the seed's diagrams).
///
/// A window must hold several periods of the slowest motion: the defaults (transient
/// 200, window 1000, in units of 1/(2s)) resolve tumbling rates down to about 3e-3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Regime {
    /// Swinging.
    SW,
    /// Intermittent.
    IM,
    /// Tumbling.
    TU,
    /// Steady (both angles locked).
    ST,
}

impl Regime {
    /// The label used in tables and plots.
    pub fn as_str(self) -> &'static str {
        match self {
            Regime::SW => "SW",
            Regime::IM => "IM",
            Regime::TU => "TU",
            Regime::ST => "ST",
        }
    }
}

impl fmt::Display for Regime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Numerical choices for one solve, in the seed's time unit 1/(2s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveOptions {
    /// Initial inclination theta0 (radians).
    pub theta0: f64,
    /// Initial phase phi0 (radians); 0 is the stress-free membrane.
    pub phi0: f64,
    /// The trajectory is kept for 0 <= T <= t_end.
    pub t_end: f64,
    /// Transient discarded before averaging.
    pub t_transient: f64,
    /// Length of the averaging window after the transient.
    pub t_average: f64,
    /// Sampling interval of the trajectory.
    pub sample_dt: f64,
    /// The integrator.
    pub integrator: Integrator,
}

/// Sampled trajectory for 0 <= T <= t_end.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Time T.
    pub t: Vec<f64>,
    /// Inclination theta (unwrapped, radians).
    pub theta: Vec<f64>,
    /// Phase phi (unwrapped, radians).
    pub phi: Vec<f64>,
    /// Shape amplitude R.
    pub r: Vec<f64>,
    /// Taylor deformation D_xy from R (Eq. 35).
    pub d_xy: Vec<f64>,
    /// Intrinsic viscosity \[eta\].
    pub eta: Vec<f64>,
}

/// Long-time figures of one case.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Normalised mean tumbling rate <theta'> / (<theta'> + <phi'>), Eq. (36); NaN for ST.
    pub tumbling_rate: f64,
    /// The regime.
    pub regime: Regime,
    /// <d theta / dT> over the window (Eq. 37).
    pub mean_dtheta: f64,
    /// <d phi / dT> over the window (Eq. 37).
    pub mean_dphi: f64,
    /// Period of R(T) (the deformation period T_D), if R oscillates.
    pub deformation_period: Option<f64>,
    /// Period-averaged R.
    pub mean_r: f64,
    /// Period-averaged D_xy (Eq. 35 of the mean R).
    pub mean_d_xy: f64,
    /// Period-averaged intrinsic viscosity.
    pub mean_eta: f64,
}

/// Integrate one case and analyse it. `keep_trajectory = false` skips storing the
/// samples up to `t_end` (sweeps need the summary only).
pub fn solve(
    model: &Model,
    opts: &SolveOptions,
    keep_trajectory: bool,
) -> Result<(Trajectory, Summary), TheoryError> {
    let t_w0 = opts.t_transient;
    let t_w1 = opts.t_transient + opts.t_average;
    let t_max = if keep_trajectory {
        opts.t_end.max(t_w1)
    } else {
        t_w1
    };
    let mut traj = Trajectory::default();
    let mut window: Vec<(f64, [f64; 5])> =
        Vec::with_capacity((opts.t_average / opts.sample_dt) as usize + 2);
    let y0 = [opts.phi0, opts.theta0, model.initial_r(), 0.0, 0.0];
    integrate(
        model,
        y0,
        0.0,
        t_max,
        opts.integrator,
        opts.sample_dt,
        |t, y| {
            if keep_trajectory && t <= opts.t_end * (1.0 + 1e-12) {
                traj.t.push(t);
                traj.theta.push(y[state::THETA]);
                traj.phi.push(y[state::PHI]);
                traj.r.push(y[state::R]);
                traj.d_xy.push(model.taylor_deformation(y[state::R]));
                traj.eta
                    .push(model.intrinsic_viscosity(y[state::PHI], y[state::THETA]));
            }
            if t >= t_w0 - 1e-9 * opts.sample_dt && t <= t_w1 + 1e-9 * opts.sample_dt {
                window.push((t, *y));
            }
        },
    )?;
    if window.len() < 3 {
        return Err(TheoryError::bad(
            "theory.t_average",
            "the averaging window holds fewer than three samples",
        ));
    }
    Ok((traj, summarise(model, &window)))
}

fn summarise(model: &Model, w: &[(f64, [f64; 5])]) -> Summary {
    let (ta, ya) = w[0];
    let (tb, yb) = w[w.len() - 1];
    let dtheta = yb[state::THETA] - ya[state::THETA];
    let dphi = yb[state::PHI] - ya[state::PHI];
    let regime = match (dtheta.abs() >= PI, dphi.abs() >= PI) {
        (false, true) => Regime::SW,
        (true, false) => Regime::TU,
        (true, true) => Regime::IM,
        (false, false) => Regime::ST,
    };
    let tumbling_rate = if regime == Regime::ST {
        f64::NAN
    } else {
        dtheta / (dtheta + dphi)
    };

    // Deformation period from upward crossings of R through its mean, with hysteresis
    // of a tenth of the swing against small wiggles.
    let n = w.len() as f64;
    let mean = w.iter().map(|(_, y)| y[state::R]).sum::<f64>() / n;
    let (lo, hi) = w
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, y)| {
            (lo.min(y[state::R]), hi.max(y[state::R]))
        });
    let band = 0.1 * (hi - lo);
    let mut crossings: Vec<(f64, [f64; 5])> = Vec::new();
    let mut armed = false;
    for pair in w.windows(2) {
        let ((t0, y0), (t1, y1)) = (pair[0], pair[1]);
        if y0[state::R] < mean - band {
            armed = true;
        }
        if armed && y0[state::R] < mean && y1[state::R] >= mean {
            let s = (mean - y0[state::R]) / (y1[state::R] - y0[state::R]);
            let mut y = [0.0; 5];
            for i in 0..5 {
                y[i] = y0[i] + s * (y1[i] - y0[i]);
            }
            crossings.push((t0 + s * (t1 - t0), y));
            armed = false;
        }
    }
    let periodic = hi - lo > 1e-9 * hi.abs().max(1e-12) && crossings.len() >= 2;
    let ((t0, y0), (t1, y1)) = if periodic {
        (crossings[0], crossings[crossings.len() - 1])
    } else {
        ((ta, ya), (tb, yb))
    };
    let span = t1 - t0;
    let mean_r = (y1[state::INT_R] - y0[state::INT_R]) / span;
    Summary {
        tumbling_rate,
        regime,
        mean_dtheta: dtheta / (tb - ta),
        mean_dphi: dphi / (tb - ta),
        deformation_period: periodic.then(|| span / (crossings.len() - 1) as f64),
        mean_r,
        mean_d_xy: model.taylor_deformation(mean_r),
        mean_eta: (y1[state::INT_ETA] - y0[state::INT_ETA]) / span,
    }
}
