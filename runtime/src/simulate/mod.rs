//! Throws: one throw integrated and judged ([`throw`]: release, range and the Table M3
//! limits), and many throws integrated at once in SIMD lanes, bit for bit as one at a
//! time ([`lanes`]).

pub mod gradient;
pub mod lanes;
pub mod throw;
