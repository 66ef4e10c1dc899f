//! The two-level lattice's mass bookkeeping: every transfer that changes the total
//! mass (the fine inner nodes' exchange with the surface, the coarse streaming between
//! nodes that stand for different volumes) booked as it happens and given back at the
//! end of each coarse step over the block's coarse surface nodes; and the total held
//! against the outer velocity faces' defect ([`FaceMass`]). The scheme and its
//! measurements are in [`crate::twolevel`]'s docs.

use crate::boundary::AxisBoundary;
use crate::d3q19::{E, OPP, Q};
use crate::facemass::{rest_slot, rest_slots, FaceMass};
use crate::twolevel::fine::{CoarseLattice, FineLattice};
use crate::twolevel::nest::Nest;
use rayon::prelude::*;

/// How many items ahead [`chunked_sum`] asks for the lines the items read: far enough
/// for the reads of a hundred links (two lines each) to be in flight at once (with 16
/// the mass book took about a third longer on one Zen 5 core and 15 % longer on two,
/// docs/lbm.md; more than 96 gained nothing there).
const AHEAD: usize = 96;

/// The sum of `term` over `items`, in chunks of fixed size summed in parallel and then in
/// order: the same bits for any thread count. `ask(item)` is called `AHEAD` items before
/// `term(item)` (to ask for the lines that the term reads: the links' slots lie
/// scattered over the block, and a sum that waits on each read is bound by latency).
fn chunked_sum<T: Sync>(
    items: &[T],
    ask: impl Fn(&T) + Sync,
    term: impl Fn(&T) -> f64 + Sync,
) -> f64 {
    let parts: Vec<f64> = items
        .par_chunks(4096)
        .map(|c| {
            c.iter().take(AHEAD).for_each(&ask);
            c.iter()
                .enumerate()
                .map(|(k, item)| {
                    if let Some(next) = c.get(k + AHEAD) {
                        ask(next);
                    }
                    term(item)
                })
                .sum()
        })
        .collect();
    parts.iter().sum()
}

/// What the mass bookkeeping holds between steps.
#[derive(Clone, Debug)]
pub(crate) struct MassBook {
    nest: Nest,
    /// Whether the interface's mass defect is given back (the default).
    on: bool,
    /// The weighted-mass change of the current coarse step so far: what the correction
    /// at the end of the coarse step gives back.
    defect: f64,
    /// The coarse links whose streaming changes the weighted mass: (the slot of
    /// population i at the site ([`FineLattice::slot_after`]), i, weight difference
    /// w(site + e_i) - w(site)), after an even and after an odd coarse step count.
    coarse_links: [Vec<(usize, usize, f64)>; 2],
    /// The fine links across the block's surface: (the slot of population i pointing
    /// inward at the surface node, i, the slot of its opposite at the inner node it
    /// enters), after an even and after an odd fine step count (the in-place block's
    /// layout alternates; the two-array block's lists are the same).
    fine_links: [Vec<(usize, usize, usize)>; 2],
    /// The slots of the rest populations of the block's coarse surface nodes, and the
    /// volume (fine cells) those nodes stand for.
    surface_rest: Vec<usize>,
    surface_volume: f64,
    /// The total mass held against the outer velocity faces' defect ([`FaceMass`], on
    /// the coarse block's face sites, each standing for 8 fine cells); `None` with
    /// periodic faces or with the correction off.
    hold: Option<(FaceMass, Vec<usize>)>,
}

impl MassBook {
    /// The bookkeeping of a fine block placed as `nest` with the fine surface nodes
    /// `surface`: its links found, the correction on, nothing held yet.
    pub(crate) fn new<C: CoarseLattice, B: FineLattice>(
        nest: Nest,
        coarse: &C,
        fine: &B,
        surface: &[[usize; 3]],
    ) -> Self {
        let mut book = Self {
            nest,
            on: true,
            defect: 0.0,
            coarse_links: [Vec::new(), Vec::new()],
            fine_links: [Vec::new(), Vec::new()],
            surface_rest: Vec::new(),
            surface_volume: 0.0,
            hold: None,
        };
        book.links(coarse, fine, surface);
        book
    }

    /// Whether the interface's mass defect is given back.
    pub(crate) fn on(&self) -> bool {
        self.on
    }

    /// Give the interface's mass defect back (`on`) or not, from now.
    pub(crate) fn set_on(&mut self, on: bool) {
        self.on = on;
        self.defect = 0.0;
    }

    /// Hold the current total mass (`mass()`, asked for only where a hold is set up)
    /// against the outer velocity faces' defect (`on`, where the coarse block has such
    /// faces) or not.
    pub(crate) fn set_face_hold<C: CoarseLattice>(
        &mut self,
        on: bool,
        coarse: &C,
        mass: impl FnOnce() -> f64,
    ) {
        let velocity = coarse.boundaries().map(|b| b == AxisBoundary::Velocity);
        self.hold = (on && velocity.contains(&true)).then(|| {
            let slots = rest_slots(coarse.dims(), velocity);
            (FaceMass::new(mass()), slots)
        });
    }

    /// Whether the total mass is held against the outer velocity faces' defect.
    pub(crate) fn face_hold(&self) -> bool {
        self.hold.is_some()
    }

    /// After a coarse step: the face sites' share of the mass held, `mass(coarse)` the
    /// current total (asked for only where the hold needs it).
    pub(crate) fn hold<C: CoarseLattice>(&mut self, coarse: &mut C, mass: impl FnOnce(&C) -> f64) {
        let Some((mut hold, slots)) = self.hold.take() else {
            return;
        };
        // the outer face nodes stand for 8 fine cells each (the fine block is at least
        // 2 coarse nodes inside)
        let volume = 8.0 * slots.len() as f64;
        let drho = hold.after_step(coarse.steps(), volume, || mass(coarse));
        if drho != 0.0 {
            coarse.add_rest_density(&slots, drho);
        }
        self.hold = Some((hold, slots));
    }

    /// The links that change the total mass, found once: coarse pairs (y, y + e_i)
    /// with different weights (next to the block's surface), and fine pairs between a
    /// surface node and an inner node.
    fn links<C: CoarseLattice, B: FineLattice>(
        &mut self,
        coarse: &C,
        fine: &B,
        surface: &[[usize; 3]],
    ) {
        let nest = self.nest;
        let (c0, k) = (nest.c0, nest.k);
        let lo = c0.map(|v| v - 1);
        let hi = [0, 1, 2].map(|a| c0[a] + k[a] + 1);
        let mut coarse_links = [Vec::new(), Vec::new()];
        for yz in lo[2]..=hi[2] {
            for yy in lo[1]..=hi[1] {
                for yx in lo[0]..=hi[0] {
                    let y = [yx, yy, yz];
                    let wy = nest.coarse_weight(y);
                    for i in 1..Q {
                        let z = [0, 1, 2].map(|a| (y[a] as i64 + E[i][a] as i64) as usize);
                        if (0..3).any(|a| z[a] < lo[a] || z[a] > hi[a]) {
                            continue; // both outside the block's cells: weight 8 and 8
                        }
                        let dw = nest.coarse_weight(z) - wy;
                        if dw != 0.0 {
                            for (parity, links) in coarse_links.iter_mut().enumerate() {
                                links.push((coarse.slot_after(i, y, parity as u64), i, dw));
                            }
                        }
                    }
                }
            }
        }
        let fb = fine;
        let m = fb.dims();
        let inner = |p: [i64; 3]| (0..3).all(|a| p[a] > 0 && p[a] < m[a] as i64 - 1);
        let mut fine_links = [Vec::new(), Vec::new()];
        for (parity, links) in fine_links.iter_mut().enumerate() {
            let steps = parity as u64;
            for s in surface {
                for i in 1..Q {
                    let n = [0, 1, 2].map(|a| s[a] as i64 + E[i][a] as i64);
                    if inner(n) {
                        let n = n.map(|v| v as usize);
                        links.push((
                            fb.slot_after(i, *s, steps),
                            i,
                            fb.slot_after(OPP[i], n, steps),
                        ));
                    }
                }
            }
        }
        self.coarse_links = coarse_links;
        self.fine_links = fine_links;
        let mut coarse_surface = Vec::new();
        for cz in c0[2]..=c0[2] + k[2] {
            for cy in c0[1]..=c0[1] + k[1] {
                for cx in c0[0]..=c0[0] + k[0] {
                    if nest.on_surface([cx, cy, cz]) {
                        coarse_surface.push([cx, cy, cz]);
                    }
                }
            }
        }
        self.surface_volume = coarse_surface.iter().map(|&c| nest.coarse_weight(c)).sum();
        self.surface_rest = coarse_surface
            .iter()
            .map(|&c| rest_slot(coarse.dims(), c))
            .collect();
    }

    /// Add to `defect` the weighted-mass change that the coarse step from the stored
    /// state will make: streaming moves f_i(y) to y + e_i, which changes the weighted
    /// sum by (w(y + e_i) - w(y)) f_i(y) wherever the weights differ.
    pub(crate) fn coarse_defect<C: CoarseLattice>(&mut self, c: &C) {
        let links = &self.coarse_links[(c.steps() % 2) as usize];
        self.defect += chunked_sum(
            links,
            |&(slot, _, _)| c.prefetch_slot(slot),
            |&(slot, i, dw)| dw * c.population_in_slot(slot, i),
        );
    }

    /// Add to `defect` the change of the fine inner nodes' mass that the fine step from
    /// the stored state will make: what they pull from the surface less what they send
    /// onto it.
    pub(crate) fn fine_defect<B: FineLattice>(&mut self, f: &B) {
        let links = &self.fine_links[(f.steps() % 2) as usize];
        let ask = |&(s, _, n): &(usize, usize, usize)| {
            f.prefetch_slot(s);
            f.prefetch_slot(n);
        };
        self.defect += chunked_sum(links, ask, |&(s, i, n)| {
            // f_i(s) enters the inner node n, which sends f_opp(n) back onto s
            f.population_in_slot(s, i) - f.population_in_slot(n, OPP[i])
        });
    }

    /// Give back the coarse step's mass defect: the total, spread over the block's
    /// coarse surface nodes in proportion to the volume each stands for, comes off their
    /// rest populations (mass only; the same density change on every surface node).
    pub(crate) fn give_back<C: CoarseLattice>(&mut self, coarse: &mut C) {
        let drho = std::mem::take(&mut self.defect) / self.surface_volume;
        // f_0 - drho on each node (its other populations, and the coarse block's
        // velocities, which it does not store, are left as they are)
        coarse.add_rest_density(&self.surface_rest, -drho);
    }

    /// The booked defect and the held mass, in the checkpoint's layout.
    pub(crate) fn checkpoint(&self, out: &mut dyn std::io::Write) -> std::io::Result<()> {
        out.write_all(&self.defect.to_bits().to_le_bytes())?;
        if let Some((hold, _)) = &self.hold {
            hold.checkpoint(out)?;
        }
        Ok(())
    }

    /// Read what [`MassBook::checkpoint`] wrote, without changing the book: the defect
    /// and the held mass, for [`MassBook::restore_from`].
    pub(crate) fn read(
        &self,
        input: &mut dyn std::io::Read,
    ) -> std::io::Result<(f64, Option<FaceMass>)> {
        let mut b8 = [0u8; 8];
        input.read_exact(&mut b8)?;
        let defect = f64::from_bits(u64::from_le_bytes(b8));
        let hold = match &self.hold {
            Some(_) => Some(FaceMass::restore(input)?),
            None => None,
        };
        Ok((defect, hold))
    }

    /// Take what [`MassBook::read`] read.
    pub(crate) fn restore_from(&mut self, (defect, hold): (f64, Option<FaceMass>)) {
        self.defect = defect;
        if let (Some(h), Some((held, _))) = (hold, &mut self.hold) {
            *held = h;
        }
    }
}
