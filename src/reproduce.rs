//! `throwsim reproduce throws`: the thesis's single throws beside its figures.

use crate::cli::Failure;
use crate::protocols::Runner;

pub fn throws(_r: &Runner) -> Result<String, Failure> {
    Err(Failure::Internal(
        "`throwsim reproduce throws` is not built yet; chapter3, chapter4 and chapter5 are".into(),
    ))
}
