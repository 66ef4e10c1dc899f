//! Which instruction set the vector builds of the kernels use: detected at run time,
//! optionally limited ([`limit_isa`], for benchmarks comparing the builds).

/// The instruction sets the vector builds of the kernel use, in increasing width.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// No vector build: the portable kernel (site by site).
    Portable,
    /// AVX2 with FMA: four f64 or eight f32 lanes.
    Avx2,
    /// AVX-512F: eight f64 or sixteen f32 lanes.
    Avx512,
}

impl Isa {
    /// The name used by the CLI and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// The widest instruction set this CPU has (detected at run time).
    pub fn detected() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 =
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
            if avx2 && std::is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if avx2 {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }
}

/// The instruction set the kernels use, chosen once per process: the widest detected
/// at the first [`isa`] call, or what [`limit_isa`] set (`u8::MAX`: not chosen yet).
static CHOSEN: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(u8::MAX);

/// Limit the kernels of this process to `isa` or narrower (benchmarks compare the
/// builds on one machine this way). The f64 results do not depend on it (every build
/// gives the reference's bits), nor do the f32 results between the AVX2 and AVX-512
/// builds; the portable kernel's f32 results are rounded differently (f64 arithmetic).
pub fn limit_isa(isa: Isa) {
    let chosen = isa.min(Isa::detected());
    CHOSEN.store(chosen as u8, std::sync::atomic::Ordering::Relaxed);
}

/// The instruction set the kernels use: the widest detected (once per process), within
/// [`limit_isa`].
pub fn isa() -> Isa {
    match CHOSEN.load(std::sync::atomic::Ordering::Relaxed) {
        0 => Isa::Portable,
        1 => Isa::Avx2,
        2 => Isa::Avx512,
        _ => {
            let detected = Isa::detected();
            CHOSEN.store(detected as u8, std::sync::atomic::Ordering::Relaxed);
            detected
        }
    }
}

/// Whether the vector kernels may run on this CPU (AVX2 and FMA detected at run time,
/// within [`limit_isa`]).
pub fn has_avx2() -> bool {
    isa() >= Isa::Avx2
}
