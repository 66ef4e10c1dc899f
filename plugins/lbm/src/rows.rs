//! Which rows of a block a step keeps velocities for and takes a body force on: the
//! shared bookkeeping of the two-array and the in-place block.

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
