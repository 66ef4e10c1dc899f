//! The regime of a simulated capsule from its unwrapped inclination theta(T), with the
//! labels of the seed's Fig. 5: SW, TU, TU-SW, TU-SW-TU.
//!
//! ## The rule
//!
//! 1. A *flip* is the moment theta enters a half-turn cell (k - 1/2) pi < theta <=
//!    (k + 1/2) pi that it has never visited before: the major axis has turned past
//!    the x2 axis once more. Swinging keeps theta inside one cell (it oscillates about
//!    a mean in (-pi/2, pi/2)); tumbling adds a flip every half turn. A theta that
//!    dithers across a cell boundary visits no new cell and adds no flip.
//! 2. The quiet time G = 2 max(median gap between flips, time to the first flip): a
//!    stretch of more than G without a flip is a swinging phase. (While tumbling, the
//!    gaps are one half-turn period each; the first flip comes after at most one.)
//! 3. The label lists the phases in order: tumbling while flips keep coming, SW for
//!    each quiet stretch longer than G (including a quiet end of the run), repeated
//!    labels merged. No flip at all is SW.
//!
//! The same rule applied to the reduced-order theory's theta(T) classifies it too, so
//! `capflow compare` can label both.

/// Flip times of an unwrapped theta(T) (rule 1).
pub fn flips(t: &[f64], theta: &[f64]) -> Vec<f64> {
    let cell = |x: f64| (x / std::f64::consts::PI).round() as i64;
    let mut out = Vec::new();
    let Some(&first) = theta.first() else {
        return out;
    };
    let (mut lo, mut hi) = (cell(first), cell(first));
    for (&ti, &x) in t.iter().zip(theta).skip(1) {
        let c = cell(x);
        if c < lo || c > hi {
            lo = lo.min(c);
            hi = hi.max(c);
            out.push(ti);
        }
    }
    out
}

/// The regime label of theta(T) sampled at `t` (the module's rule), and the number of
/// flips it saw.
pub fn classify(t: &[f64], theta: &[f64]) -> (String, usize) {
    let f = flips(t, theta);
    if f.is_empty() || t.is_empty() {
        return ("SW".into(), 0);
    }
    let (t0, t1) = (t[0], t[t.len() - 1]);
    let mut gaps: Vec<f64> = f.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    let median = if gaps.is_empty() {
        0.0
    } else {
        gaps[gaps.len() / 2]
    };
    let quiet = 2.0 * median.max(f[0] - t0);
    let mut phases: Vec<&str> = vec!["TU"];
    let push = |p: &'static str, phases: &mut Vec<&str>| {
        if phases.last() != Some(&p) {
            phases.push(p);
        }
    };
    for w in f.windows(2) {
        if w[1] - w[0] > quiet {
            push("SW", &mut phases);
        }
        push("TU", &mut phases);
    }
    if t1 - f[f.len() - 1] > quiet {
        push("SW", &mut phases);
    }
    (phases.join("-"), f.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn series(f: impl Fn(f64) -> f64, t_end: f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..=(t_end * 20.0) as usize)
            .map(|k| k as f64 / 20.0)
            .collect();
        let th = t.iter().map(|&x| f(x)).collect();
        (t, th)
    }

    #[test]
    fn swinging_about_a_mean_is_sw() {
        let (t, th) = series(|x| 0.5 + 0.4 * (x * 1.3).sin(), 40.0);
        assert_eq!(classify(&t, &th), ("SW".into(), 0));
    }

    #[test]
    fn steady_rotation_is_tu() {
        let (t, th) = series(|x| PI / 4.0 - 0.5 * x, 40.0);
        let (label, n) = classify(&t, &th);
        assert_eq!(label, "TU");
        assert_eq!(n, 6, "20 rad of rotation crosses six half-turn boundaries");
    }

    #[test]
    fn tumbling_then_swinging_then_tumbling() {
        // rotate until T = 10, hold (swing) until T = 25, rotate again to T = 40
        let rot = |x: f64| PI / 4.0 - 0.8 * x;
        let f = move |x: f64| {
            if x < 10.0 {
                rot(x)
            } else if x < 25.0 {
                rot(10.0) + 0.2 * ((x - 10.0) * 2.0).sin()
            } else {
                rot(10.0) - 0.8 * (x - 25.0)
            }
        };
        let (t, th) = series(f, 40.0);
        assert_eq!(classify(&t, &th).0, "TU-SW-TU");
        let (t2, th2) = series(f, 24.0);
        assert_eq!(classify(&t2, &th2).0, "TU-SW");
    }

    #[test]
    fn dithering_across_a_cell_boundary_is_no_flip() {
        let (t, th) = series(|x| PI / 2.0 + 0.01 * (x * 7.0).sin(), 40.0);
        assert!(flips(&t, &th).len() <= 1);
        assert_eq!(classify(&t, &th).0, "TU-SW");
    }
}
