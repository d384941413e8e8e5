//! Heap tuple identifiers as the index stores them.

/// A heap TID: block and line pointer offset. Ordered as PostgreSQL orders
/// TIDs (block, then offset), which is also the order of [`HeapTid::number`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct HeapTid {
    pub block: u32,
    pub offset: u16,
}

impl HeapTid {
    pub const fn new(block: u32, offset: u16) -> HeapTid {
        HeapTid { block, offset }
    }

    /// The TID as one ordered number: block << 16 | offset.
    pub const fn number(self) -> u64 {
        (self.block as u64) << 16 | self.offset as u64
    }

    /// The TID of a [`HeapTid::number`] (the bits above 48 are ignored).
    pub const fn from_number(n: u64) -> HeapTid {
        HeapTid {
            block: (n >> 16) as u32,
            offset: n as u16,
        }
    }
}

impl std::fmt::Display for HeapTid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({},{})", self.block, self.offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn number_round_trip_and_order(a: (u32, u16), b: (u32, u16)) {
            let (x, y) = (HeapTid::new(a.0, a.1), HeapTid::new(b.0, b.1));
            prop_assert_eq!(HeapTid::from_number(x.number()), x);
            prop_assert_eq!(x.cmp(&y), x.number().cmp(&y.number()));
            prop_assert_eq!(x.cmp(&y), a.cmp(&b));
        }
    }
}
