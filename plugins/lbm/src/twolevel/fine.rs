//! What the two-level lattice needs of its blocks ([`FineLattice`] of the fine one,
//! [`CoarseLattice`] of the coarse one), for the two-array [`UniformBlock`] and the
//! in-place [`InPlaceBlock`]: the interface sets and reads post-collision populations
//! by position (the fine surface after every step, the coarse nodes inside the block at
//! restriction, the coarse interface nodes' pulls before the coarse step), so either
//! layout serves, with the same populations bit for bit.

use crate::block::UniformBlock;
use crate::boundary::AxisBoundary;
use crate::collision::Collision;
use crate::d3q19::Q;
use crate::inplace::InPlaceBlock;
use crate::storage::Storage;
use crate::uniform::Lattice;
use capflow_core::FlowField;
use rayon::prelude::*;

/// A site's initial state from its position: (rho, u, grad u) ([`UniformBlock::initialise`]).
pub type SiteState<'a> = &'a dyn Fn([usize; 3]) -> (f64, [f64; 3], [[f64; 3]; 3]);

/// A block of the two-level lattice: a [`Lattice`] whose post-collision populations
/// can be set and read by site (the fine block, with interface faces on every axis).
pub trait FineLattice: Lattice + Sized {
    /// A block of `n` sites with `boundary` on every axis (interface faces for the fine
    /// block, the box's faces for the coarse one), relaxation time `tau` and
    /// `collision`, driven by `flow` (in its lattice units, origin at the lattice
    /// position `origin`) and initialised to it.
    fn driven_block(
        n: [usize; 3],
        tau: f64,
        collision: Collision,
        boundary: AxisBoundary,
        flow: Box<dyn FlowField>,
        origin: [f64; 3],
    ) -> Self;
    /// Relaxation time of the even moments.
    fn tau(&self) -> f64;
    /// Relaxation time of the odd moments.
    fn tau_odd(&self) -> f64;
    /// Density and velocity of site (x, y, z) from its post-collision populations `f`
    /// (half-force corrected, as [`Lattice::moments`]).
    fn moments_of(&self, f: &[f64; Q], x: usize, y: usize, z: usize) -> (f64, [f64; 3]);
    /// Overwrite the post-collision populations of runs of sites along x
    /// ([`UniformBlock::set_runs`]).
    fn set_runs(&mut self, runs: &[([usize; 3], usize)], values: &[[f64; Q]]);
    /// Where the post-collision population `i` of site `p` is held after a step count
    /// of the parity of `steps`: the slot for [`FineLattice::population_in_slot`].
    fn slot_after(&self, i: usize, p: [usize; 3], steps: u64) -> usize;
    /// The value in `slot` as population `i`.
    fn population_in_slot(&self, slot: usize, i: usize) -> f64;
    /// Ask for the cache line of `slot` (a hint for a later
    /// [`FineLattice::population_in_slot`]).
    fn prefetch_slot(&self, slot: usize);
    /// Set every site from `state(x) = (rho, u, grad u)` ([`UniformBlock::initialise`]).
    fn initialise_with(&mut self, state: SiteState<'_>);
    /// Have the next step set the block's surface sites (z, y, x order) to `values`,
    /// each plane's right after its rows ([`InPlaceBlock::set_surface_after_step`]:
    /// swapped in, `values` coming back with the block's previous buffer); false,
    /// `values` untouched, where the block has no such step (the caller then sets them
    /// after the step, [`FineLattice::set_runs`]).
    fn set_surface_after_step(&mut self, values: &mut Vec<[f64; Q]>) -> bool {
        let _ = values;
        false
    }
}

/// A coarse block of the two-level lattice: a block with the box's faces on every axis
/// (periodic or Zou-He), read and written by position as a fine block is.
pub trait CoarseLattice: FineLattice + Clone {
    /// The 19 populations that site `c` will pull in the next step: the
    /// post-collision population i of c - e_i, for a site whose neighbours all lie in
    /// the block.
    fn pulled_site(&self, c: [usize; 3]) -> [f64; Q];
    /// Ask for the cache lines that [`CoarseLattice::pulled_site`] of `c` reads (a hint;
    /// nothing where the block has none).
    fn prefetch_pulled(&self, c: [usize; 3]) {
        let _ = c;
    }
    /// Change the post-collision populations of runs of sites (all of one length, in
    /// (z, y, x) order without overlap), `group` consecutive runs at a time, the groups
    /// in parallel: each group's populations read into a buffer population by
    /// population, run by run (`buf[(i * rows + r) * len + j]`, as
    /// [`Lattice::population_row`] reads them), `update(state, g, buf, force)` called
    /// on it (g the group's index, `state` the task's, from `init`, `force` the block's
    /// body force) and the buffer set back ([`FineLattice::set_runs`]). The in-place
    /// block writes each group back right after reading it
    /// ([`InPlaceBlock::update_runs`], the same bits).
    fn update_runs<T, I, F>(
        &mut self,
        runs: &[([usize; 3], usize)],
        group: usize,
        init: I,
        update: F,
    ) where
        I: Fn() -> T + Sync + Send,
        F: Fn(&mut T, usize, &mut [f64], Option<&[[f64; 3]]>) + Sync + Send,
    {
        let len = crate::rows::update_run_len(runs, self.dims());
        assert!(group > 0, "update_runs: a group of no runs");
        // the buffer kept between calls (one a coarse step), as `set_runs` wants it
        let mut values = RUN_VALUES.take();
        values.resize(runs.len() * len, [0.0; Q]);
        let this = &*self;
        let force = this.fields().force();
        values
            .par_chunks_mut(group * len.max(1))
            .zip(runs.par_chunks(group))
            .enumerate()
            .for_each_init(
                || (init(), Vec::new()),
                |(state, buf), (g, (vals, chunk))| {
                    let rows = chunk.len();
                    buf.resize(Q * rows * len, 0.0);
                    for i in 0..Q {
                        for (r, &([x0, y, z], _)) in chunk.iter().enumerate() {
                            let row = &mut buf[(i * rows + r) * len..][..len];
                            this.population_row(i, y, z, x0, row);
                        }
                    }
                    update(state, g, buf, force);
                    for (q, v) in vals.iter_mut().enumerate() {
                        for (i, v) in v.iter_mut().enumerate() {
                            *v = buf[i * rows * len + q];
                        }
                    }
                },
            );
        self.set_runs(runs, &values);
        RUN_VALUES.set(values);
    }
}

thread_local! {
    /// The runs' new populations, node by node, of [`CoarseLattice::update_runs`]'s
    /// default (the two-array block's), kept for the next call.
    static RUN_VALUES: std::cell::Cell<Vec<[f64; Q]>> = const { std::cell::Cell::new(Vec::new()) };
}

/// The traits by the blocks' own methods of the same names.
macro_rules! fine_lattice {
    ($t:ident $(, $surface:ident, $prefetch:ident, $update:ident)?) => {
        impl<S: Storage> FineLattice for $t<S> {
            fn driven_block(
                n: [usize; 3],
                tau: f64,
                collision: Collision,
                boundary: AxisBoundary,
                flow: Box<dyn FlowField>,
                origin: [f64; 3],
            ) -> Self {
                let mut b = $t::<S>::new(n, tau, collision)
                    .with_boundaries([boundary; 3])
                    .with_imposed_flow(flow, origin);
                b.initialise_to_imposed_flow();
                b
            }
            fn tau(&self) -> f64 {
                $t::tau(self)
            }
            fn tau_odd(&self) -> f64 {
                $t::tau_odd(self)
            }
            fn moments_of(&self, f: &[f64; Q], x: usize, y: usize, z: usize) -> (f64, [f64; 3]) {
                $t::moments_of(self, f, x, y, z)
            }
            fn set_runs(&mut self, runs: &[([usize; 3], usize)], values: &[[f64; Q]]) {
                $t::set_runs(self, runs, values)
            }
            fn slot_after(&self, i: usize, p: [usize; 3], steps: u64) -> usize {
                $t::slot_after(self, i, p, steps)
            }
            fn population_in_slot(&self, slot: usize, i: usize) -> f64 {
                $t::population_in_slot(self, slot, i)
            }
            fn prefetch_slot(&self, slot: usize) {
                $t::prefetch_slot(self, slot)
            }
            fn initialise_with(&mut self, state: SiteState<'_>) {
                self.initialise(state)
            }
            $(
                fn set_surface_after_step(&mut self, values: &mut Vec<[f64; Q]>) -> bool {
                    $t::$surface(self, values);
                    true
                }
            )?
        }
        impl<S: Storage> CoarseLattice for $t<S> {
            fn pulled_site(&self, c: [usize; 3]) -> [f64; Q] {
                $t::pulled_site(self, c)
            }
            $(
                fn prefetch_pulled(&self, c: [usize; 3]) {
                    $t::$prefetch(self, c)
                }
                fn update_runs<T, I, F>(
                    &mut self,
                    runs: &[([usize; 3], usize)],
                    group: usize,
                    init: I,
                    update: F,
                ) where
                    I: Fn() -> T + Sync + Send,
                    F: Fn(&mut T, usize, &mut [f64], Option<&[[f64; 3]]>) + Sync + Send,
                {
                    $t::$update(self, runs, group, init, update)
                }
            )?
        }
    };
}
fine_lattice!(UniformBlock);
fine_lattice!(
    InPlaceBlock,
    set_surface_after_step,
    prefetch_pulled,
    update_runs
);
