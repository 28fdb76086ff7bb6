//! A stable hash of a task's canonical inputs, for names that re-planning
//! reproduces. FNV-1a (64 bit): fixed by its definition, unlike
//! `std::hash::DefaultHasher`, whose algorithm may change between Rust
//! releases and would rename every output.

/// Hashes a sequence of labelled parts. Each part is length-prefixed, so
/// `["ab", "c"]` and `["a", "bc"]` differ.
#[derive(Debug, Clone)]
pub struct StableHash(u64);

const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const PRIME: u64 = 0x0000_0100_0000_01b3;

impl Default for StableHash {
    fn default() -> Self {
        Self(OFFSET)
    }
}

impl StableHash {
    pub fn part(&mut self, bytes: &[u8]) -> &mut Self {
        for b in (bytes.len() as u64).to_le_bytes().iter().chain(bytes) {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(PRIME);
        }
        self
    }

    /// 12 hex digits (48 bits, ample for the tasks of a study) of the
    /// state after a final mix (splitmix64's): FNV-1a alone changes the
    /// high bits little for inputs that differ in their last bytes, such as
    /// seeds 1 and 2, and the names should look as different as they are.
    pub fn short(&self) -> String {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        format!("{:012x}", z >> 16)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_values_and_framing() {
        // The value is part of every output name: it must never change.
        assert_eq!(
            StableHash::default().part(b"table3").short(),
            "63cce6451d03"
        );
        let ab_c = StableHash::default().part(b"ab").part(b"c").short();
        let a_bc = StableHash::default().part(b"a").part(b"bc").short();
        assert_ne!(ab_c, a_bc);
    }
}
