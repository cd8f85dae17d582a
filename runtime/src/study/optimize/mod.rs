//! A continuous search for the longest acceptable throw, in two layers:
//!
//! - [`nelder_mead`]: a bounded Nelder–Mead simplex search with restarts, for any
//!   objective that returns a value to minimise and a constraint violation, knowing
//!   nothing of arms;
//! - [`arm`]: a throw's range as a function of named activation times (and spec numbers),
//!   built by the same spec edits and validation as `throwsim throw` and `throwsim
//!   batch` ([`crate::study::experiment::Variable::apply`]), with Table M3's limits as
//!   the constraints;
//! - [`sqp`] (with its subproblem [`qp`]): a gradient-based search with inequality
//!   constraints, for an objective that also returns exact gradients (the throw's, from
//!   [`crate::simulate::gradient`]);
//! - [`cma_es`]: an ask/tell CMA-ES, a global option whose populations the arm
//!   evaluates in SIMD lanes;
//! - [`envelope`]: how the optimum's range moves with a spec number, by the envelope
//!   theorem at the optimum (`optimize --wrt`).

pub mod arm;
pub mod cma_es;
pub mod envelope;
pub mod nelder_mead;
pub mod qp;
pub mod sqp;
