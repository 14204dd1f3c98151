//! Bounds in steps or seconds, converted to steps at the caller's step size.
//!
//! A bound written in steps (`[0,15]`) is used as it is. A bound in seconds (`[0,3s]`,
//! `[0, 0.5s]`, `[0,500ms]`) is converted at [`crate::CompileOptions::step`], the trace's step
//! (an episode's world step, 0.2 s; a recording's, 0.1 s, for an audit), **exactly**: it must be
//! a whole number of steps (to the nanosecond: the step is taken to the nearest nanosecond),
//! else the formula is refused with the bound's column. rtamt, crmonitor's engine, refuses such
//! bounds too ("The operator bound must be a multiple of the sampling period"), and a rounded
//! bound would silently change a rule between a 0.2 s episode and a 0.1 s recording: `0.5s` is
//! 5 steps of 0.1 s but neither 2 nor 3 steps of 0.2 s say the same. A bound in seconds without
//! a step size is refused, and so is a bound above [`crate::CompileOptions::max_bound`] steps.

use crate::compile::{CompileError, CompileOptions};
use crate::formula::{Amount, Bound, Interval};
use thiserror::Error;

/// The duration of one trace step, to the nanosecond (never zero).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct StepSize {
    nanos: u64,
}

/// Why a step size is refused.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
#[error("step size {seconds} s is not a positive duration of at least 1 ns and at most 1 hour")]
pub struct StepSizeError {
    /// The refused value.
    pub seconds: f64,
}

impl StepSize {
    /// A step of `seconds` (such as the world's 0.2), rounded to the nearest nanosecond.
    pub fn from_seconds(seconds: f64) -> Result<StepSize, StepSizeError> {
        let nanos = (seconds * 1e9).round();
        if !seconds.is_finite() || !(1.0..=3.6e12).contains(&nanos) {
            return Err(StepSizeError { seconds });
        }
        Ok(StepSize {
            nanos: nanos as u64,
        })
    }

    /// A step of `nanos` nanoseconds; `None` for 0.
    pub fn from_nanos(nanos: u64) -> Option<StepSize> {
        (nanos > 0).then_some(StepSize { nanos })
    }

    /// The step in nanoseconds.
    pub fn nanos(self) -> u64 {
        self.nanos
    }

    /// The step in seconds.
    pub fn seconds(self) -> f64 {
        self.nanos as f64 / 1e9
    }
}

impl std::fmt::Display for StepSize {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", Bound::nanos(self.nanos))
    }
}

/// The number of steps of `bound` under `options`.
pub(crate) fn steps(bound: &Bound, options: &CompileOptions) -> Result<u32, CompileError> {
    let fail = |message: String| CompileError::Bound {
        column: bound.column,
        message,
    };
    let n = match bound.amount {
        Amount::Steps(n) => u64::from(n),
        Amount::Nanos(0) => 0,
        Amount::Nanos(ns) => {
            let Some(step) = options.step else {
                return Err(fail(format!(
                    "bound {bound} is in seconds, but no step size was given to convert it to \
                     steps (write it in steps, or set the step)"
                )));
            };
            if ns % step.nanos != 0 {
                let ratio = (ns as f64 / step.nanos as f64 * 1000.0).round() / 1000.0;
                return Err(fail(format!(
                    "bound {bound} is {ratio} steps of {step}, not a whole number: a bound in \
                     seconds must be a multiple of the step"
                )));
            }
            ns / step.nanos
        }
    };
    if n > u64::from(options.max_bound) {
        return Err(fail(format!(
            "bound {bound} is {n} steps, more than the limit of {} steps (max_bound)",
            options.max_bound
        )));
    }
    Ok(n as u32)
}

/// The steps `(a, b)` of an interval under `options`.
pub(crate) fn interval(
    iv: &Interval,
    options: &CompileOptions,
) -> Result<(u32, u32), CompileError> {
    Ok((steps(&iv.lo, options)?, steps(&iv.hi, options)?))
}
