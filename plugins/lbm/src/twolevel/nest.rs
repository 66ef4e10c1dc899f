//! Where the fine block sits in the coarse one: coarse nodes `c0 ..= c0 + k` along each
//! axis (`2 k + 1` fine nodes), and what follows from that alone (the index of the
//! cube of coarse nodes around the block, the volume each coarse node stands for).

/// The fine block's place in the coarse block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Nest {
    /// Coarse index of the fine block's node 0 along each axis.
    pub(crate) c0: [usize; 3],
    /// Coarse spacings across the fine block along each axis.
    pub(crate) k: [usize; 3],
}

impl Nest {
    /// Nodes per axis of the cube `c0 - 1 ..= c0 + k + 1` around the block.
    pub(crate) fn side(&self) -> [usize; 3] {
        self.k.map(|v| v + 3)
    }

    /// Index of coarse node `c` in arrays over the cube around the block.
    pub(crate) fn cube_index(&self, c: [usize; 3]) -> usize {
        let d = [0, 1, 2].map(|a| c[a] + 1 - self.c0[a]);
        (d[2] * (self.k[1] + 3) + d[1]) * (self.k[0] + 3) + d[0]
    }

    /// The coarse node at index `j` of the cube around the block.
    pub(crate) fn cube_node(&self, j: usize) -> [usize; 3] {
        let side = self.side();
        let d = [
            j % side[0],
            (j / side[0]) % side[1],
            j / (side[0] * side[1]),
        ];
        [0, 1, 2].map(|a| self.c0[a] + d[a] - 1)
    }

    /// Volume (in fine cells) that coarse node `c` stands for: its cell of 2^3 fine
    /// cells less the part that the fine block's inner nodes cover (the fine nodes
    /// strictly inside the block, each one fine cell). The coarse nodes strictly inside
    /// get 0, those on the interface 6 (face), 7.5 (edge) or 7.875 (corner).
    pub(crate) fn coarse_weight(&self, c: [usize; 3]) -> f64 {
        let mut covered = 1.0;
        for a in 0..3 {
            let (lo, hi) = (
                2.0 * self.c0[a] as f64 + 0.5,
                2.0 * (self.c0[a] + self.k[a]) as f64 - 0.5,
            );
            let x = 2.0 * c[a] as f64;
            covered *= ((x + 1.0).min(hi) - (x - 1.0).max(lo)).max(0.0);
        }
        8.0 - covered
    }

    /// Whether coarse node `c` is on the block's surface (0 < weight < 8).
    pub(crate) fn on_surface(&self, c: [usize; 3]) -> bool {
        let inside = (0..3).all(|a| (self.c0[a]..=self.c0[a] + self.k[a]).contains(&c[a]));
        inside && (0..3).any(|a| c[a] == self.c0[a] || c[a] == self.c0[a] + self.k[a])
    }
}
