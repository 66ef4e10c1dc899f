//! How a block stores its populations: f64, or f32 holding the deviation from the rest
//! state ([`Storage`]).

/// How populations are stored: f64, or f32 holding f_i - w_i (the deviation from the
/// rest state), so that round-off acts on the small deviations of a low-Mach flow
/// rather than on f_i ~ w_i. Arithmetic is f64, except in the vector kernel for f32
/// storage, which computes in f32 on the deviations themselves (eight sites per
/// instruction; within 1.3e-9 of the f64 arithmetic in the tests). The vector builds
/// exist for these two types (`crate::vector` picks them by type); any other storage
/// type runs the portable kernel.
pub trait Storage: Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static {
    /// The name used by the CLI and in reports.
    const NAME: &'static str;
    /// The population from its stored value; `w` is its lattice weight.
    fn load(self, w: f64) -> f64;
    /// The stored value of population `v` with lattice weight `w`.
    fn store(v: f64, w: f64) -> Self;
    /// The stored bits, widened (for checkpoints that restore every bit).
    fn bits(self) -> u64;
    /// The inverse of [`Storage::bits`].
    fn from_bits(b: u64) -> Self;
}

impl Storage for f64 {
    const NAME: &'static str = "f64";
    #[inline(always)]
    fn load(self, _w: f64) -> f64 {
        self
    }
    #[inline(always)]
    fn store(v: f64, _w: f64) -> Self {
        v
    }
    fn bits(self) -> u64 {
        self.to_bits()
    }
    fn from_bits(b: u64) -> Self {
        f64::from_bits(b)
    }
}

impl Storage for f32 {
    const NAME: &'static str = "f32";
    #[inline(always)]
    fn load(self, w: f64) -> f64 {
        self as f64 + w
    }
    #[inline(always)]
    fn store(v: f64, w: f64) -> Self {
        (v - w) as f32
    }
    fn bits(self) -> u64 {
        self.to_bits() as u64
    }
    fn from_bits(b: u64) -> Self {
        f32::from_bits(b as u32)
    }
}
