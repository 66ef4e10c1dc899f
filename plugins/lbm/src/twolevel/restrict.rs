//! The restriction's per-node formula ([`crate::twolevel::interface::Interface::restrict`])
//! over the coarse nodes of a plane in blocks of 32, population by population: each loop
//! runs over a block's nodes with a handful of live values, so the compiler puts four
//! nodes in a register (AVX2, chosen at run time) or two (the portable x86-64 build),
//! where the node-by-node formula keeps 19-value arrays of two states in flight and runs
//! scalar; a block's arrays stay in the L1 cache (over a whole plane at once they did
//! not, and the formula gained nothing: docs/lbm.md).
//!
//! Bit for bit the node-by-node formula: every value is computed by the same operations
//! in the same order ([`crate::d3q19::density_momentum`], the half-force correction of
//! [`crate::twolevel::FineLattice::moments_of`], [`crate::d3q19::equilibria`]); no
//! operation is fused (Rust never contracts a multiply and an add), so the AVX2 build
//! gives the same bits as the portable one. Tested against the node-by-node formula on
//! both builds (the AVX2 one where the CPU has it).

use crate::d3q19::{E, Q, W};
use crate::isa::{isa, Isa};

/// What [`restrict_nodes`] reads besides the coarse nodes' populations, for the `n`
/// nodes q of a plane: the fine nodes' populations `f` (`f[i * n + q]`) and half forces
/// `hf` (`hf[a * n + q]`, component a), and the coincident coarse nodes' half forces
/// `hc`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Nodes<'a> {
    /// The fine nodes' populations.
    pub f: &'a [f64],
    /// The fine nodes' half forces (zero without a force field).
    pub hf: &'a [f64],
    /// The coarse nodes' half forces.
    pub hc: &'a [f64],
}

/// Work space of [`restrict_nodes`], kept between calls (one per thread).
#[derive(Debug, Default)]
pub(crate) struct Work {
    /// Density, velocity (three components) and u.u of the fine nodes, then of the
    /// coarse nodes, `n` values each.
    moments: Vec<f64>,
    /// e_i.u of the current population, for the fine and the coarse nodes.
    eu: Vec<f64>,
    /// The restricted populations, population by population (`i * n + q`).
    out: Vec<f64>,
}

/// For the `n` nodes q of a plane, the coarse nodes' post-collision populations `c`
/// (`c[i * n + q]`) replaced by the restricted ones, `eq_i(rho_f, u_f) + (c_i -
/// eq_i(rho_c, u_c))`, where (rho_f, u_f) are the density and half-force-corrected
/// velocity of the fine node's populations and (rho_c, u_c) the same of the coarse
/// node's own ([`Nodes`]).
pub(crate) fn restrict_nodes(nodes: Nodes<'_>, c: &mut [f64], work: &mut Work) {
    let n = c.len() / Q;
    let Nodes { f, hf, hc } = nodes;
    assert!(f.len() == Q * n && c.len() == Q * n && hf.len() == 3 * n && hc.len() == 3 * n);
    prepare(work, n);
    #[cfg(target_arch = "x86_64")]
    if isa() >= Isa::Avx2 {
        // SAFETY: the CPU has AVX2 and FMA (detected by `isa`)
        #[allow(unsafe_code)]
        unsafe {
            restrict_avx2(nodes, c, work)
        };
        return;
    }
    restrict_body(nodes, c, work);
}

/// The work space sized for a block of nodes.
fn prepare(work: &mut Work, n: usize) {
    let n = n.min(BLOCK);
    work.moments.resize(10 * n, 0.0);
    work.eu.resize(2 * n, 0.0);
    work.out.resize(Q * n, 0.0);
}

/// [`restrict_body`] built for AVX2 (no fused operation: the same bits).
///
/// # Safety
/// The CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(unsafe_code)]
unsafe fn restrict_avx2(nodes: Nodes<'_>, c: &mut [f64], work: &mut Work) {
    restrict_body(nodes, c, work)
}

/// Density, half-force-corrected velocity and u.u of `n` nodes' populations `f`
/// (`f[i * n + q]`) into `m` (rho, u_x, u_y, u_z, u.u; `n` values each): the sums of
/// [`crate::d3q19::density_momentum`] term by term in its order (from +0.0, i
/// ascending, `+ f_i` or `- f_i` by the sign of e_ia), then u_a = (m_a - h_a) / rho.
#[inline(always)]
fn moments(f: &[f64], h: &[f64], stride: usize, q0: usize, m: &mut [f64]) {
    let n = m.len() / 5;
    let (rho, rest) = m.split_at_mut(n);
    let (mom, uu) = rest.split_at_mut(3 * n);
    rho.fill(0.0);
    mom.fill(0.0);
    for i in 0..Q {
        let fi = &f[i * stride + q0..][..n];
        for (r, v) in rho.iter_mut().zip(fi) {
            *r += *v;
        }
        for (a, ma) in mom.chunks_exact_mut(n).enumerate() {
            match E[i][a] {
                1 => ma.iter_mut().zip(fi).for_each(|(m, v)| *m += *v),
                -1 => ma.iter_mut().zip(fi).for_each(|(m, v)| *m -= *v),
                _ => {}
            }
        }
    }
    for (a, ma) in mom.chunks_exact_mut(n).enumerate() {
        let ha = &h[a * stride + q0..][..n];
        for ((u, h), r) in ma.iter_mut().zip(ha).zip(&*rho) {
            *u = (*u - *h) / *r;
        }
    }
    let (ux, rest) = mom.split_at(n);
    let (uy, uz) = rest.split_at(n);
    for (q, s) in uu.iter_mut().enumerate() {
        *s = ux[q] * ux[q] + uy[q] * uy[q] + uz[q] * uz[q];
    }
}

/// e_i.u of the nodes with velocities `u` (`u[a * n + q]`) into `eu`, as
/// [`crate::d3q19::equilibria`] forms it: the nonzero components only, the first one
/// negated where e_ia = -1, the second added or subtracted (0 for the rest population).
#[inline(always)]
fn dot(i: usize, u: &[f64], eu: &mut [f64]) {
    let n = eu.len();
    let mut axes = [(0, 0); 2];
    let mut k = 0;
    for a in 0..3 {
        if E[i][a] != 0 {
            axes[k] = (a, E[i][a]);
            k += 1;
        }
    }
    let comp = |a: usize| &u[a * n..(a + 1) * n];
    match axes[..k] {
        [] => eu.fill(0.0),
        [(a, 1)] => eu.copy_from_slice(comp(a)),
        [(a, _)] => eu.iter_mut().zip(comp(a)).for_each(|(e, v)| *e = -*v),
        [(a, sa), (b, sb)] => {
            let (ua, ub) = (comp(a), comp(b));
            let it = eu.iter_mut().zip(ua.iter().zip(ub));
            match (sa, sb) {
                (1, 1) => it.for_each(|(e, (x, y))| *e = *x + *y),
                (1, _) => it.for_each(|(e, (x, y))| *e = *x - *y),
                (_, 1) => it.for_each(|(e, (x, y))| *e = -*x + *y),
                _ => it.for_each(|(e, (x, y))| *e = -*x - *y),
            }
        }
        _ => unreachable!("a D3Q19 velocity has at most two nonzero components"),
    }
}

/// Nodes per block of [`restrict_body`]: a block's populations, moments and results
/// (about 10 kB at 32 nodes) stay in the L1 cache.
const BLOCK: usize = 32;

/// The formula of [`restrict_nodes`], block of nodes by block.
#[inline(always)]
fn restrict_body(nodes: Nodes<'_>, c: &mut [f64], work: &mut Work) {
    let n = c.len() / Q;
    for q0 in (0..n).step_by(BLOCK) {
        restrict_block(nodes, c, n, q0..n.min(q0 + BLOCK), work);
    }
}

/// The formula of [`restrict_nodes`] for the nodes `q0 .. q1` of planes of `stride`
/// nodes, population by population over the nodes: the results into the work space,
/// then over the nodes' populations in `c` (which the formula reads first).
#[inline(always)]
fn restrict_block(
    nodes: Nodes<'_>,
    c: &mut [f64],
    stride: usize,
    std::ops::Range { start: q0, end: q1 }: std::ops::Range<usize>,
    work: &mut Work,
) {
    let n = q1 - q0;
    let Nodes { f, hf, hc } = nodes;
    let (mf, mc) = work.moments[..10 * n].split_at_mut(5 * n);
    moments(f, hf, stride, q0, mf);
    moments(c, hc, stride, q0, mc);
    let (euf, euc) = work.eu[..2 * n].split_at_mut(n);
    for (i, o) in work.out[..Q * n].chunks_exact_mut(n).enumerate() {
        let ci = &c[i * stride + q0..][..n];
        dot(i, &mf[n..4 * n], euf);
        dot(i, &mc[n..4 * n], euc);
        let w = W[i];
        let (rf, uuf) = (&mf[..n], &mf[4 * n..]);
        let (rc, uuc) = (&mc[..n], &mc[4 * n..]);
        for q in 0..n {
            let (ef, ec) = (euf[q], euc[q]);
            let eqf = w * rf[q] * (1.0 + 3.0 * ef + 4.5 * ef * ef - 1.5 * uuf[q]);
            let eqc = w * rc[q] * (1.0 + 3.0 * ec + 4.5 * ec * ec - 1.5 * uuc[q]);
            o[q] = eqf + (ci[q] - eqc);
        }
    }
    for (i, o) in work.out[..Q * n].chunks_exact(n).enumerate() {
        c[i * stride + q0..][..n].copy_from_slice(o);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::d3q19::{density_momentum, equilibria};

    /// The node-by-node formula the restriction used before (interface.rs).
    fn reference(f: &[f64; Q], hf: [f64; 3], c: &[f64; Q], hc: [f64; 3]) -> [f64; Q] {
        let m = |p: &[f64; Q], h: [f64; 3]| {
            let (rho, m) = density_momentum(p);
            (rho, [0, 1, 2].map(|a| (m[a] - h[a]) / rho))
        };
        let ((rho, u), (rc, uc)) = (m(f, hf), m(c, hc));
        let (eq, eqc) = (equilibria(rho, u), equilibria(rc, uc));
        std::array::from_fn(|i| eq[i] + (c[i] - eqc[i]))
    }

    /// Populations near equilibrium at a velocity of a few 1e-2, with a deterministic
    /// scatter (no two nodes alike; some half forces exactly zero, some negative zero).
    fn populations(n: usize, seed: u64) -> (Vec<[f64; Q]>, Vec<[f64; 3]>) {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut pops = Vec::new();
        let mut half = Vec::new();
        for q in 0..n {
            let u = [
                0.1 * next(),
                0.1 * next(),
                if q % 7 == 0 { 0.0 } else { next() },
            ];
            let eq = equilibria(1.0 + 0.02 * next(), u);
            pops.push(std::array::from_fn(|i| eq[i] * (1.0 + 1e-3 * next())));
            half.push(match q % 3 {
                0 => [0.0; 3],
                1 => [-0.0, 1e-5 * next(), 0.0],
                _ => [1e-5 * next(), 1e-5 * next(), 1e-5 * next()],
            });
        }
        (pops, half)
    }

    fn soa<const K: usize>(v: &[[f64; K]]) -> Vec<f64> {
        (0..K).flat_map(|i| v.iter().map(move |p| p[i])).collect()
    }

    #[test]
    fn plane_formula_is_the_node_formula_bit_for_bit() {
        let n = 29 * 27 + 3; // not a multiple of any vector width
        let (f, hf) = populations(n, 1);
        let (c, hc) = populations(n, 2);
        let want: Vec<[f64; Q]> = (0..n)
            .map(|q| reference(&f[q], hf[q], &c[q], hc[q]))
            .collect();
        let bits = |v: &[[f64; Q]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        let (f, hf, c, hc) = (soa(&f), soa(&hf), soa(&c), soa(&hc));
        let nodes = Nodes {
            f: &f,
            hf: &hf,
            hc: &hc,
        };
        // the builds called directly (the process-wide choice left to other tests)
        let mut builds: Vec<(&str, Build)> = vec![("portable", |p, c, w| {
            prepare(w, c.len() / Q);
            restrict_body(p, c, w)
        })];
        #[cfg(target_arch = "x86_64")]
        if Isa::detected() >= Isa::Avx2 {
            builds.push(("avx2", |p, c, w| {
                prepare(w, c.len() / Q);
                // SAFETY: the CPU has AVX2 and FMA (checked above)
                #[allow(unsafe_code)]
                unsafe {
                    restrict_avx2(p, c, w)
                }
            }));
        } else {
            println!("notice: this CPU has no AVX2: the restriction's AVX2 build is not tested");
        }
        builds.push(("dispatched", restrict_nodes));
        let want = bits(&want);
        for (name, build) in builds {
            let mut work = Work::default();
            // twice with the same work space: nothing left from the first call matters
            for _ in 0..2 {
                let mut out = c.clone();
                build(nodes, &mut out, &mut work);
                let got: Vec<[f64; Q]> = (0..n)
                    .map(|q| std::array::from_fn(|i| out[i * n + q]))
                    .collect();
                assert_eq!(bits(&got), want, "{name} build");
            }
        }
    }

    type Build = fn(Nodes<'_>, &mut [f64], &mut Work);
}
