//! Linearly implicit Rosenbrock integrators for small stiff ODE systems.
//!
//! Generic over [`System`]; knows nothing of arms.

mod system;

pub use system::System;
