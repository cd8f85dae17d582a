//! Linearly implicit Rosenbrock integrators for small stiff ODE systems.
//!
//! Generic over [`System`]; knows nothing of arms.
//!
//! ```
//! use rosenbrock::{problems, Method, Options, Rosenbrock};
//!
//! let mut p = problems::hires();
//! let solver = Rosenbrock::new(Method::Rodas5P, Options::tolerances(1e-8, 1e-10));
//! let mut y = p.y0.clone();
//! let mut samples = Vec::new();
//! let stats = solver
//!     .integrate(&mut p.system, p.t0, &mut y, p.t_end, &[1.0, 10.0, 100.0], |t, y| {
//!         samples.push((t, y[0]))
//!     })
//!     .unwrap();
//! assert_eq!(samples.len(), 3);
//! assert!((y[0] - p.y_end[0]).abs() < 1e-8);
//! assert!(stats.accepted > 0);
//! ```
//!
//! # Methods
//!
//! | [`Method`] | order | stages (f evals/step) | dense output | source |
//! |---|---|---|---|---|
//! | `Rodas5P` | 5(4) | 8 (8) | order 4, stiffly accurate | Steinebach, BIT 63:27 (2023) |
//! | `Rodas4` | 4(3) | 6 (6) | order 3, stiffly accurate | Hairer & Wanner II, `rodas.f` |
//! | `Ros3p` | 3(2) | 3 (2) | cubic Hermite | Lang & Verwer, BIT 41:731 (2001) |
//! | `Rosenbrock23` | 2(3) | 3 (2, FSAL) | Shampine's, order 2 | Shampine & Reichelt (1997) |
//!
//! ROS3P's published error estimate is blind on linear problems (its embedded formula
//! has the method's own stability function); see [`Method::Ros3p`]. Rosenbrock23 is the
//! low-order method to use with error control.
//!
//! All share one stepping core ([`Rosenbrock`]) driven by a [`Tableau`] in the
//! W-transformed form of Hairer & Wanner (see [`tableau`]): one Jacobian, one ∂f/∂t and
//! one LU factorisation of `I/(hγ) − J` per step, reused by all stages and by rejected
//! retries of the step (only the LU is redone for the new h).
//!
//! # Step control
//!
//! Hairer's weighted RMS error norm, Gustafsson's predictive controller as in `rodas.f`
//! (safety 0.9, step ratio in [0.2, 6], no growth right after a rejection), Hairer's
//! starting-step heuristic, `h_min`/`h_max`/`max_steps`, scalar or per-component
//! tolerances. Non-finite trial results are rejected and the step cut by 5; a singular
//! matrix halves the step, up to 5 times in a row. Breakpoints of the system are stepped
//! onto exactly and restart the step control. A fixed-step mode
//! ([`Options::fixed_step`]) serves convergence studies and comparisons with explicit
//! methods.
//!
//! # One step control, one arithmetic, for one solve and for lanes
//!
//! The step control is one state machine per solve (`control.rs`): it runs until it
//! needs an evaluation (f, J and ∂f/∂t at a step's start, the starting-step probe, a
//! Hermite point, or an attempt) and waits for it. [`Rosenbrock::integrate_with`] runs one
//! machine and serves each request at once with any [`linalg::Backend`];
//! [`Rosenbrock::integrate_lanes`] runs one machine per SIMD lane and serves each kind of
//! request for all lanes waiting for it in one call of a [`LaneSystem`]. Stage assembly,
//! the error norm, the dense-output coefficients (`step.rs`) and the structured W solve
//! ([`linalg::MechanicalBlocks`]) are written once over the number type
//! [`lanes::Real`](::lanes::Real) (`f64`, or `F64s<L>` for `L` lanes), so a task in a lane
//! is bitwise the same solve run alone.
//!
//! # Sensitivities
//!
//! [`Rosenbrock::integrate_sensitivities`] carries `∂y/∂p` for `P` parameters through the
//! same steps, by running the stage arithmetic over [`lanes::Dual`](::lanes::Dual) numbers with a
//! system's f, J and ∂f/∂t over dual numbers ([`Sensitivities`]): the exact derivative of
//! the discrete scheme, with the jump terms of breakpoints that move with a parameter,
//! and the derivatives in the error norm or not ([`SensitivityControl`]). See
//! [`sensitivity`].
//!
//! # Storage
//!
//! [`Rosenbrock::integrate`] sizes its workspace at run time (nalgebra `DMatrix`, one
//! allocation set per solve plus one matrix per LU); [`Rosenbrock::integrate_sized`] takes
//! `[f64; N]` and keeps everything on the stack (nalgebra `SMatrix`), allocating nothing;
//! [`Rosenbrock::integrate_lanes`] allocates its workspace once per call.
//!
#![doc = include_str!("../PERFORMANCE.md")]
// Index loops over several stage arrays at once read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

mod control;
mod error;
pub mod lanes;
pub mod linalg;
mod one;
mod options;
pub mod problems;
pub mod sensitivity;
mod solver;
mod step;
mod system;
pub mod tableau;

pub use crate::lanes::{LaneStats, LaneSystem, LaneTask};
pub use error::{ErrorKind, IntegrationError};
pub use options::{Options, RestartStep, Stats, Tolerance};
pub use sensitivity::{Sensitivities, SensitivityControl};
pub use solver::Rosenbrock;
pub use system::System;
pub use tableau::{Method, Tableau, UnknownMethod};
