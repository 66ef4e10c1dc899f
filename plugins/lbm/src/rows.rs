//! The fields a block keeps beside its populations ([`SiteFields`]: the body force and
//! the velocity field), and which rows of a block a step keeps velocities for and
//! takes a body force on: shared by the two-array and the in-place block.

use std::cell::RefCell;

/// Rows (z range, y range) whose velocities a step keeps (`set_velocity_rows`).
pub type RowRanges = (std::ops::Range<usize>, std::ops::Range<usize>);

/// Whether row (y, z) is among `rows` (None: every row).
#[inline]
pub(crate) fn keeps(rows: Option<&RowRanges>, y: usize, z: usize) -> bool {
    rows.is_none_or(|(zr, yr)| zr.contains(&z) && yr.contains(&y))
}

thread_local! {
    /// The velocities of a row whose velocities the step does not keep: the kernels
    /// write them here, in L1, instead of to the field (no memory traffic); never read.
    pub(crate) static VEL_SCRATCH: RefCell<Vec<[f64; 3]>> = const { RefCell::new(Vec::new()) };
}

/// Where the values of each run of `set_runs` start (runs `(start, len)` along x in a
/// block of `n` sites, `values` values in all).
///
/// # Panics
/// If `values` is not one per site, a run leaves the block, or the runs are not ordered
/// by z.
pub(crate) fn run_offsets(
    runs: &[([usize; 3], usize)],
    values: usize,
    n: [usize; 3],
) -> Vec<usize> {
    let [nx, ny, nz] = n;
    assert!(
        runs.iter().map(|r| r.1).sum::<usize>() == values
            && runs.windows(2).all(|w| w[0].0[2] <= w[1].0[2])
            && runs
                .iter()
                .all(|(p, len)| p[0] + len <= nx && p[1] < ny && p[2] < nz),
        "set_runs: one value per site, the runs inside the block and ordered by z"
    );
    let mut offset = Vec::with_capacity(runs.len());
    let mut at = 0;
    for r in runs {
        offset.push(at);
        at += r.1;
    }
    offset
}

/// The common length of the runs of `update_runs` (runs `(start, len)` along x in a
/// block of `n` sites; 0 without runs).
///
/// # Panics
/// If the runs differ in length, one leaves the block, or they are not in strictly
/// increasing (z, y, x) order without overlap (so that no two runs share a site).
pub(crate) fn update_run_len(runs: &[([usize; 3], usize)], n: [usize; 3]) -> usize {
    let [nx, ny, nz] = n;
    let len = runs.first().map_or(0, |r| r.1);
    let before = |a: &([usize; 3], usize), b: &([usize; 3], usize)| {
        let ([ax, ay, az], [bx, by, bz]) = (a.0, b.0);
        (az, ay) < (bz, by) || ((az, ay) == (bz, by) && ax + a.1 <= bx)
    };
    assert!(
        runs.iter()
            .all(|(p, l)| *l == len && p[0] + l <= nx && p[1] < ny && p[2] < nz)
            && runs.windows(2).all(|w| before(&w[0], &w[1])),
        "update_runs: runs of one length inside the block, in (z, y, x) order without overlap"
    );
    len
}

/// The body force of row (y, z) of a block of `nx` x `ny` rows per plane, where the row
/// carries one: inside the rows the force may touch (`rows`; `None`: anywhere) and not
/// zero on every site (such rows take the collision without source terms).
pub(crate) fn row_force<'a>(
    force: Option<&'a [[f64; 3]]>,
    rows: Option<&(std::ops::Range<usize>, std::ops::Range<usize>)>,
    [nx, ny]: [usize; 2],
    y: usize,
    z: usize,
) -> Option<&'a [[f64; 3]]> {
    let in_rows = rows.is_none_or(|(zr, yr)| zr.contains(&z) && yr.contains(&y));
    force
        .filter(|_| in_rows)
        .map(|f| &f[(z * ny + y) * nx..(z * ny + y + 1) * nx])
        .filter(|r| r.iter().any(|f| f[0] != 0.0 || f[1] != 0.0 || f[2] != 0.0))
}

/// The per-site fields of a block beside its populations: the body-force density (with
/// the rows it may touch) and the velocity field (with the rows whose velocities the
/// steps store), x fastest. The two-array and the in-place block hold one each
/// (`fields()`, `fields_mut()`).
#[derive(Clone, Debug)]
pub struct SiteFields {
    pub(crate) force: Option<Vec<[f64; 3]>>,
    /// Rows (z range, y range) outside which the force is known to be zero, so the
    /// step neither reads it nor adds source terms there; `None`: anywhere.
    pub(crate) force_rows: Option<RowRanges>,
    /// Rows whose velocities the steps write into the field (None: all).
    pub(crate) velocity_rows: Option<RowRanges>,
    /// The velocity field (Eq. 27) of the current state, kept up to date by the
    /// collision (which computes it anyway) on `velocity_rows`.
    pub(crate) velocity: Vec<[f64; 3]>,
}

impl SiteFields {
    /// The fields of a block of `sites` sites: no force, a zero velocity field, every
    /// row's velocities stored.
    pub(crate) fn new(sites: usize) -> Self {
        Self {
            force: None,
            force_rows: None,
            velocity_rows: None,
            velocity: vec![[0.0; 3]; sites],
        }
    }

    /// The velocity field of the current state (Eq. 27, half-force corrected), x
    /// fastest: the value the block's `moments` gives, computed once per step by the
    /// collision (on the rows of [`SiteFields::set_velocity_rows`]; the others keep the
    /// values of the last step that wrote them).
    pub fn velocity(&self) -> &[[f64; 3]] {
        &self.velocity
    }

    /// The rows (z range, y range) whose velocities the following steps write into the
    /// velocity field; None (the default): every row. The other rows' velocities are
    /// computed all the same (the collision needs them) but not stored: a solver that
    /// reads velocities only on some rows (an immersed boundary's stencils) saves the
    /// field's memory traffic. The populations do not depend on it.
    pub fn set_velocity_rows(&mut self, rows: Option<RowRanges>) {
        self.velocity_rows = rows;
    }

    /// The rows set by [`SiteFields::set_velocity_rows`].
    pub fn velocity_rows(&self) -> Option<&RowRanges> {
        self.velocity_rows.as_ref()
    }

    /// Set a per-site body-force density (lattice units), x fastest; `None` removes it.
    /// Panics unless there is one force per site.
    pub fn set_force(&mut self, force: Option<Vec<[f64; 3]>>) {
        if let Some(f) = &force {
            assert_eq!(f.len(), self.velocity.len(), "one force per site");
        }
        self.force = force;
    }

    /// The body-force field (x fastest), created at zero if there was none. The step
    /// then reads it on every row.
    pub fn force_mut(&mut self) -> &mut [[f64; 3]] {
        self.force_rows = None;
        let sites = self.velocity.len();
        self.force.get_or_insert_with(|| vec![[0.0; 3]; sites])
    }

    /// The body-force field, with the caller's promise that it stays zero outside the
    /// rows with z in `z` and y in `y` until the next call of either `force` method:
    /// the step skips the force on the other rows (the immersed boundary touches only
    /// the rows around the capsule).
    pub fn force_in_rows_mut(
        &mut self,
        z: std::ops::Range<usize>,
        y: std::ops::Range<usize>,
    ) -> &mut [[f64; 3]] {
        self.force_rows = Some((z, y));
        let sites = self.velocity.len();
        self.force.get_or_insert_with(|| vec![[0.0; 3]; sites])
    }

    /// The body-force field (x fastest), if one is set.
    pub fn force(&self) -> Option<&[[f64; 3]]> {
        self.force.as_deref()
    }

    /// The rows (z range, y range) outside which the force is known to be zero
    /// ([`SiteFields::force_in_rows_mut`]); `None`: it may be nonzero anywhere.
    pub fn force_rows(&self) -> Option<&RowRanges> {
        self.force_rows.as_ref()
    }
}

/// Ask the processor to fetch the cache line holding `at` (a hint: x86_64 `prefetcht0`;
/// nothing elsewhere). Never reads or faults, whatever the address.
#[inline(always)]
pub(crate) fn prefetch_line<T>(at: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that never faults, whatever the address
    #[allow(unsafe_code)]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(at as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = at;
}

/// Ask the processor to fetch the cache lines of `values` (a hint: x86_64 `prefetcht0`
/// on each 64-byte line they touch; nothing elsewhere). No value is read or changed.
pub(crate) fn prefetch<T>(values: &[T]) {
    prefetch_span(values.as_ptr(), values.len());
}

/// Ask for the cache lines of the `count` values from `p` on (a hint, which never
/// faults: the values need not be in an allocation).
#[inline]
pub(crate) fn prefetch_span<T>(p: *const T, count: usize) {
    let start = p as usize;
    let end = start + count * std::mem::size_of::<T>();
    // from the line holding the first value to the one holding the last
    let mut line = start & !63;
    while line < end {
        prefetch_line(line as *const u8);
        line += 64;
    }
}
