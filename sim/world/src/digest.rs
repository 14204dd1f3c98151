//! State digests: a 64-bit mix over `u64` words (floats enter through `f64::to_bits`), so equal
//! digests mean bit-identical states with overwhelming probability and the value is the same
//! on every run of the same binary.

/// An incremental digest.
#[derive(Debug, Clone, Copy)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Self::new()
    }
}

impl Digest {
    /// A fresh digest.
    pub fn new() -> Self {
        Self(0x243f_6a88_85a3_08d3)
    }

    /// Mixes in a word.
    pub fn u64(&mut self, w: u64) {
        self.0 = splitmix(self.0 ^ w);
    }

    /// Mixes in a float by its bits.
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }

    /// The digest value.
    pub fn finish(&self) -> u64 {
        splitmix(self.0)
    }
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_and_bits_matter() {
        let mut a = Digest::new();
        a.f64(1.0);
        a.f64(2.0);
        let mut b = Digest::new();
        b.f64(2.0);
        b.f64(1.0);
        assert_ne!(a.finish(), b.finish());
        let mut c = Digest::new();
        c.f64(0.0);
        let mut d = Digest::new();
        d.f64(-0.0);
        assert_ne!(c.finish(), d.finish(), "digests see the sign bit");
    }
}
