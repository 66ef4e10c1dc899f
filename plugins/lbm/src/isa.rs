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

/// The widest instruction set the kernels may use, as set by [`limit_isa`] (none: the
/// widest detected).
static LIMIT: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(u8::MAX);

/// Limit the kernels of this process to `isa` or narrower (benchmarks compare the
/// builds on one machine this way). The f64 results do not depend on it (every build
/// gives the reference's bits), nor do the f32 results between the AVX2 and AVX-512
/// builds; the portable kernel's f32 results are rounded differently (f64 arithmetic).
pub fn limit_isa(isa: Isa) {
    LIMIT.store(isa as u8, std::sync::atomic::Ordering::Relaxed);
}

/// The instruction set the kernels use: the widest detected, within [`limit_isa`].
pub fn isa() -> Isa {
    let limit = LIMIT.load(std::sync::atomic::Ordering::Relaxed);
    let detected = Isa::detected();
    [Isa::Portable, Isa::Avx2, Isa::Avx512]
        .into_iter()
        .filter(|i| *i <= detected && (*i as u8) <= limit)
        .max()
        .unwrap_or(Isa::Portable)
}

/// Whether the vector kernels may run on this CPU (AVX2 and FMA detected at run time,
/// within [`limit_isa`]).
pub fn has_avx2() -> bool {
    isa() >= Isa::Avx2
}
