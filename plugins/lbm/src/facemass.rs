//! Holding the fluid's total mass against the Zou-He faces' truncation error.
//!
//! Zou-He velocity faces (and the imposed state on edges and corners) do not conserve
//! mass: the populations a face site loses and those the rule rebuilds differ by a
//! truncation term of second order in the flow's gradient, O((s dt)^2) per face site
//! and step for a linear flow of strain rate s, whatever the box. With velocity
//! prescribed on every face nothing else fixes the mean density, so it drifts, and a
//! falling mean density is a uniform dilatation of the fluid: div u = -(d rho/dt)/rho
//! everywhere, the capsule included (docs/capsule.md, "Volume conservation": in the
//! seed's Xi = 5 case the capsule swelled at the fluid's rate, 1.4e-4 per unit T on the
//! uniform lattice and 7e-4 on the two-level one, whose coarse faces have twice the
//! strain rate per step). Measured on an empty box with the imposed flow: the defect
//! per step scales as s^2 times the number of face sites, vanishes in simple shear and
//! is as large on faces without normal flow as on the others.
//!
//! [`FaceMass`] gives the defect back where it arises: every [`FaceMass::EVERY`] steps
//! the total mass is measured and the rate at which mass is added on the face sites'
//! rest populations (mass only, no momentum) over the next `EVERY` steps is set to
//! give back the deficit against the mass at the start. About half of what is given
//! back stays (the rest leaves through the faces again: measured 0.53 on 16^3), so the
//! deficit settles geometrically, by a factor of about 0.47 per interval, at an
//! interval's defect over that share: a constant offset of the mean density (2.7e-3 of
//! the mass in the test's aggressive set-up, s = 0.002 per step on 16^3; of order 1e-5
//! on the uniform and 1e-4 on the two-level lattice in the seed's case), not a drift.
//! The measurement (a pass over the populations, about half a step) every 64 steps and
//! the additions cost about 1 % of a step. Holding the mass is the incompressible
//! fluid's condition that the net flux through the box vanishes. The correction is a
//! boundary source, not a volume correction of the capsule: inside the box the lattice
//! Boltzmann dynamics is untouched.

/// The controller of the mass given back on the velocity faces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceMass {
    /// The total mass to hold (the initial one).
    target: f64,
    /// Density added to every face site's rest population per step.
    rate: f64,
}

impl FaceMass {
    /// Steps between two measurements of the total mass.
    pub const EVERY: u64 = 64;

    /// Hold the total mass `target`.
    pub fn new(target: f64) -> Self {
        Self { target, rate: 0.0 }
    }

    /// The density to add to each face site after step number `steps` (the count after
    /// the step), measuring the total mass with `mass` every [`FaceMass::EVERY`] steps;
    /// `face_volume` is the mass one unit of density on every face site stands for.
    pub fn after_step(&mut self, steps: u64, face_volume: f64, mass: impl FnOnce() -> f64) -> f64 {
        if steps.is_multiple_of(Self::EVERY) && face_volume > 0.0 {
            self.rate = (self.target - mass()) / (Self::EVERY as f64 * face_volume);
        }
        self.rate
    }

    /// Write the controller's state (its tag, target and rate).
    pub fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        out.write_all(b"CFMH")?;
        out.write_all(&self.target.to_bits().to_le_bytes())?;
        out.write_all(&self.rate.to_bits().to_le_bytes())
    }

    /// Read a state written by [`FaceMass::checkpoint`].
    pub fn restore(input: &mut dyn std::io::Read) -> std::io::Result<Self> {
        let mut tag = [0u8; 4];
        input.read_exact(&mut tag)?;
        if &tag != b"CFMH" {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "the checkpoint does not hold the face mass correction this lattice uses",
            ));
        }
        let mut b = [0u8; 8];
        input.read_exact(&mut b)?;
        let target = f64::from_bits(u64::from_le_bytes(b));
        input.read_exact(&mut b)?;
        let rate = f64::from_bits(u64::from_le_bytes(b));
        Ok(Self { target, rate })
    }
}

/// The sites of a block of `n` sites on a face of an axis with `velocity[a]` set,
/// edges and corners included, in storage order (x fastest).
pub(crate) fn face_sites(n: [usize; 3], velocity: [bool; 3]) -> Vec<[usize; 3]> {
    let on = |a: usize, c: usize| velocity[a] && (c == 0 || c + 1 == n[a]);
    let mut out = Vec::new();
    for z in 0..n[2] {
        for y in 0..n[1] {
            if on(1, y) || on(2, z) {
                out.extend((0..n[0]).map(|x| [x, y, z]));
            } else if velocity[0] {
                out.push([0, y, z]);
                if n[0] > 1 {
                    out.push([n[0] - 1, y, z]);
                }
            }
        }
    }
    out
}

/// The storage indices of the rest population (population 0, which both blocks keep in
/// its site's own slot) of the [`face_sites`] of a block of `n` sites.
pub(crate) fn rest_slots(n: [usize; 3], velocity: [bool; 3]) -> Vec<usize> {
    face_sites(n, velocity)
        .into_iter()
        .map(|p| rest_slot(n, p))
        .collect()
}

/// The storage index of site `p`'s rest population in a block of `n` sites, for
/// `add_rest_density` (the same in both blocks' layouts, the rest population staying
/// in its site's own slot).
pub(crate) fn rest_slot(n: [usize; 3], [x, y, z]: [usize; 3]) -> usize {
    (z * crate::d3q19::Q * n[1] + y) * n[0] + x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The face sites of a box are its sites less the inner ones, each once.
    #[test]
    fn face_sites_are_the_shell() {
        let n = [5, 4, 6];
        let all = face_sites(n, [true; 3]);
        assert_eq!(all.len(), 5 * 4 * 6 - 3 * 2 * 4);
        let mut sorted = all.clone();
        sorted.dedup();
        assert_eq!(sorted.len(), all.len());
        // z periodic: the x and y faces only
        assert_eq!(
            face_sites(n, [true, true, false]).len(),
            (5 * 4 - 3 * 2) * 6
        );
        assert!(face_sites(n, [false; 3]).is_empty());
    }

    /// The controller gives back the deficit measured at a check over the next
    /// interval, and survives a checkpoint.
    #[test]
    fn rate_gives_back_the_deficit() {
        let mut h = FaceMass::new(100.0);
        assert_eq!(h.after_step(1, 10.0, || unreachable!()), 0.0);
        let r = h.after_step(FaceMass::EVERY, 10.0, || 99.0);
        assert!((r * FaceMass::EVERY as f64 * 10.0 - 1.0).abs() < 1e-15);
        let mut buf = Vec::new();
        h.checkpoint(&mut buf).unwrap();
        assert_eq!(FaceMass::restore(&mut buf.as_slice()).unwrap(), h);
        assert!(FaceMass::restore(&mut &b"CFL2xxxxxxxxxxxxxxxx"[..]).is_err());
    }
}
