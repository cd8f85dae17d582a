//! Per-lane booleans for branch-free selection.

use crate::F64s;

/// `L` lane booleans, each stored as a `u64` that is all ones (true) or zero (false).
///
/// This is the form a packed comparison (`cmppd`) produces, so a comparison is one
/// instruction and [`Mask::select`] is an `and`/`andnot`/`or` (or a blend) on the same
/// registers. When everything is inlined LLVM generates the same code for a
/// `[bool; L]` mask (the bench groups `mask_u64` and `mask_bool` measure the same within
/// noise), but a `[bool; L]` kept in memory (a struct field, an argument of a call that
/// is not inlined) has to be narrowed to bytes and widened back at every use; this form
/// never needs a conversion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(64))]
pub struct Mask<const L: usize>([u64; L]);

#[inline(always)]
fn bits(b: bool) -> u64 {
    0u64.wrapping_sub(b as u64)
}

impl<const L: usize> Mask<L> {
    /// From raw lanes that must each be `0` or `!0` (checked in debug builds).
    #[inline(always)]
    pub(crate) fn from_bits(m: [u64; L]) -> Self {
        debug_assert!(m.iter().all(|&b| b == 0 || b == !0));
        Self(m)
    }

    /// All lanes `b`.
    #[inline(always)]
    pub fn splat(b: bool) -> Self {
        Self([bits(b); L])
    }

    /// Lane `i` is `a[i]`.
    #[inline(always)]
    pub fn from_array(a: [bool; L]) -> Self {
        let mut m = [0u64; L];
        for i in 0..L {
            m[i] = bits(a[i]);
        }
        Self(m)
    }

    /// The lanes as booleans.
    #[inline(always)]
    pub fn to_array(self) -> [bool; L] {
        let mut a = [false; L];
        for i in 0..L {
            a[i] = self.0[i] != 0;
        }
        a
    }

    /// Lane `i`. Panics if `i >= L`.
    #[inline(always)]
    pub fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }

    /// Per lane `if self { if_true } else { if_false }`. Both sides are always
    /// evaluated (they are values), so this is only a blend of bits: a NaN or infinity
    /// on the unselected side does no harm.
    #[inline(always)]
    pub fn select(self, if_true: F64s<L>, if_false: F64s<L>) -> F64s<L> {
        let mut out = [0.0; L];
        for i in 0..L {
            let m = self.0[i];
            out[i] = f64::from_bits((if_true.0[i].to_bits() & m) | (if_false.0[i].to_bits() & !m));
        }
        F64s(out)
    }

    /// Lane-wise `self && o`.
    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        let mut m = [0u64; L];
        for i in 0..L {
            m[i] = self.0[i] & o.0[i];
        }
        Self(m)
    }

    /// Lane-wise `self || o`.
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        let mut m = [0u64; L];
        for i in 0..L {
            m[i] = self.0[i] | o.0[i];
        }
        Self(m)
    }

    /// Lane-wise `!self` (also available as the `!` operator).
    #[inline(always)]
    #[allow(clippy::should_implement_trait)] // `Not` is implemented too; this is the method form.
    pub fn not(self) -> Self {
        let mut m = [0u64; L];
        for i in 0..L {
            m[i] = !self.0[i];
        }
        Self(m)
    }

    /// Whether any lane is true.
    #[inline(always)]
    pub fn any(self) -> bool {
        let mut acc = 0u64;
        for i in 0..L {
            acc |= self.0[i];
        }
        acc != 0
    }

    /// Whether every lane is true (true for `L = 0`).
    #[inline(always)]
    pub fn all(self) -> bool {
        let mut acc = !0u64;
        for i in 0..L {
            acc &= self.0[i];
        }
        acc != 0
    }
}

impl<const L: usize> std::ops::Not for Mask<L> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Mask::not(self)
    }
}

impl<const L: usize> std::ops::BitAnd for Mask<L> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        self.and(o)
    }
}

impl<const L: usize> std::ops::BitOr for Mask<L> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        self.or(o)
    }
}
