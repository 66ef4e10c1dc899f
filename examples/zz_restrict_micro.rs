#![allow(missing_docs, unsafe_code)]
use capflow::lbm::d3q19::{density_momentum, equilibria, Q};
use std::time::Instant;

const L: usize = 8;

#[inline(always)]
fn node(f: &[f64; Q], c: &[f64; Q], half: [f64; 3]) -> [f64; Q] {
    let (rho, m) = density_momentum(f);
    let u = [0, 1, 2].map(|a| (m[a] - half[a]) / rho);
    let (rc, mc) = density_momentum(c);
    let uc = [0, 1, 2].map(|a| (mc[a] - 0.0) / rc);
    let (eq, eqc) = (equilibria(rho, u), equilibria(rc, uc));
    std::array::from_fn(|i| eq[i] + (c[i] - eqc[i]))
}

/// lanes: f[i][l], c[i][l], half[a][l] -> out[l][i]
#[inline(always)]
fn lanes(f: &[[f64; L]; Q], c: &[[f64; L]; Q], half: &[[f64; L]; 3], out: &mut [[f64; Q]; L]) {
    for l in 0..L {
        let fl: [f64; Q] = std::array::from_fn(|i| f[i][l]);
        let cl: [f64; Q] = std::array::from_fn(|i| c[i][l]);
        out[l] = node(&fl, &cl, [half[0][l], half[1][l], half[2][l]]);
    }
}

#[target_feature(enable = "avx2,fma")]
unsafe fn lanes_avx2(
    f: &[[f64; L]; Q],
    c: &[[f64; L]; Q],
    half: &[[f64; L]; 3],
    out: &mut [[f64; Q]; L],
) {
    lanes(f, c, half, out)
}

fn main() {
    let n = 20000 / L;
    let mut f = vec![[[0.0; L]; Q]; n];
    let mut c = vec![[[0.0; L]; Q]; n];
    let mut h = vec![[[0.0; L]; 3]; n];
    for k in 0..n {
        for i in 0..Q {
            for l in 0..L {
                let x = ((k * 31 + i * 7 + l * 3) % 101) as f64 / 1000.0;
                f[k][i][l] = capflow::lbm::d3q19::W[i] * (1.0 + x);
                c[k][i][l] = capflow::lbm::d3q19::W[i] * (1.0 - 0.5 * x);
            }
        }
        for a in 0..3 {
            for l in 0..L {
                h[k][a][l] = 1e-5 * (a + l) as f64;
            }
        }
    }
    let mut o1 = vec![[[0.0; Q]; L]; n];
    let mut o2 = vec![[[0.0; Q]; L]; n];
    for round in 0..3 {
        let t = Instant::now();
        for _ in 0..50 {
            for k in 0..n {
                for l in 0..L {
                    let fl: [f64; Q] = std::array::from_fn(|i| f[k][i][l]);
                    let cl: [f64; Q] = std::array::from_fn(|i| c[k][i][l]);
                    o1[k][l] =
                        std::hint::black_box(node(&fl, &cl, [h[k][0][l], h[k][1][l], h[k][2][l]]));
                }
            }
        }
        let a = t.elapsed().as_secs_f64() / 50.0 / (n * L) as f64 * 1e9;
        let t = Instant::now();
        for _ in 0..50 {
            for k in 0..n {
                unsafe { lanes_avx2(&f[k], &c[k], &h[k], &mut o2[k]) };
                std::hint::black_box(&o2[k]);
            }
        }
        let b = t.elapsed().as_secs_f64() / 50.0 / (n * L) as f64 * 1e9;
        let t = Instant::now();
        for _ in 0..50 {
            for k in 0..n {
                lanes(&f[k], &c[k], &h[k], &mut o2[k]);
                std::hint::black_box(&o2[k]);
            }
        }
        let d = t.elapsed().as_secs_f64() / 50.0 / (n * L) as f64 * 1e9;
        let same = o1
            .iter()
            .flatten()
            .flatten()
            .zip(o2.iter().flatten().flatten())
            .all(|(x, y)| x.to_bits() == y.to_bits());
        println!("round {round}: scalar {a:.1} ns/node, lanes avx2 {b:.1}, lanes sse2 {d:.1}, same bits {same}");
    }
}
