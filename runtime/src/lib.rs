//! The throwsim runtime: the generated arm model, the hand-written reference, schedules,
//! and (re-exported) the Rosenbrock integrators.

pub mod analysis;
pub mod arm;
pub mod batch;
pub mod experiment;
pub mod generated;
pub mod kinematics;
pub mod lane_throws;
pub mod optimize;
pub mod reference;
pub mod schedule;
pub mod throw;

pub use rosenbrock as integrate;
