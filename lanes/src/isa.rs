//! One binary for every x86-64 CPU: the lane kernels compiled once per instruction-set
//! level and the widest level the running CPU has chosen at run time.
//!
//! A binary built for the baseline x86-64 target has only 2-wide SSE2; one built with
//! `-C target-cpu=native` dies with SIGILL on an older CPU. Instead, the code that does
//! the lane arithmetic is a [`Kernel`], and [`Isa::run`] runs it inside a function
//! compiled with `#[target_feature]` for the level chosen, so a lane of eight `f64`
//! becomes `ymm` or `zmm` instructions where the CPU has them.
//!
//! For the level to apply, the kernel's body must be compiled *inside* that function:
//! everything [`Kernel::run`] calls on its hot path has to be inlined into it (marked
//! `#[inline(always)]`; a function LLVM decides not to inline, a closure included, is
//! compiled once, for the baseline). Code off the hot path may stay out of line.
//!
//! The numbers do not depend on the level: the lane operations are IEEE `+ − × ÷`,
//! `sqrt`, comparisons and bit operations, Rust never fuses `a·b + c` (FMA being
//! available changes nothing), and this crate's kernels use nothing else. The tests run
//! one batch at every level the machine has and compare the results bit for bit.

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

/// The environment variable that forces a level (`baseline`, `avx2`, `avx512`), for
/// measuring one level against another or ruling out the dispatch.
pub const ISA_ENV: &str = "THROWSIM_ISA";

/// An instruction-set level the lane kernels are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// What the compile target guarantees (SSE2 on x86-64): runs on every CPU.
    Baseline,
    /// x86-64-v3: AVX2, FMA, BMI1/2 (Haswell, Zen 1 and later).
    Avx2,
    /// x86-64-v4: AVX-512 F, BW, CD, DQ, VL (Skylake-SP, Ice Lake, Zen 4 and later).
    Avx512,
}

/// Why a forced level cannot be used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum IsaError {
    /// Not one of the level names.
    Unknown(String),
    /// A level this CPU (or this build's architecture) does not have.
    Unsupported(Isa),
}

impl fmt::Display for IsaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IsaError::Unknown(s) => write!(
                f,
                "{ISA_ENV}={s:?} is not an instruction-set level: expected one of {}",
                Isa::ALL.map(Isa::name).join(", ")
            ),
            IsaError::Unsupported(isa) => write!(
                f,
                "{ISA_ENV}={} asks for a level this CPU does not have (it has: {})",
                isa.name(),
                Isa::supported_names()
            ),
        }
    }
}

impl std::error::Error for IsaError {}

impl FromStr for Isa {
    type Err = IsaError;
    fn from_str(s: &str) -> Result<Isa, IsaError> {
        Isa::ALL
            .into_iter()
            .find(|i| i.name() == s)
            .ok_or_else(|| IsaError::Unknown(s.to_string()))
    }
}

impl fmt::Display for Isa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Code to run at an instruction-set level (see the module docs): its `run` and what
/// that calls on the hot path are `#[inline(always)]`.
pub trait Kernel {
    /// What the kernel returns.
    type Output;
    /// The work. Implementations mark it `#[inline(always)]`.
    fn run(self) -> Self::Output;
}

impl Isa {
    /// Every level, narrowest first.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// The name `THROWSIM_ISA` and the reports use.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Whether the running CPU has this level: detected once per process, so that
    /// [`Isa::run`]'s check on every call is one load.
    pub fn is_supported(self) -> bool {
        static SUPPORTED: OnceLock<[bool; 3]> = OnceLock::new();
        SUPPORTED.get_or_init(|| Isa::ALL.map(Isa::detect))[self as usize]
    }

    /// The CPU's answer for this level (feature detection).
    fn detect(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
                    && std::arch::is_x86_feature_detected!("bmi1")
                    && std::arch::is_x86_feature_detected!("bmi2")
                    && std::arch::is_x86_feature_detected!("lzcnt")
                    && std::arch::is_x86_feature_detected!("popcnt")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                Isa::Avx2.detect()
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512cd")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The levels the running CPU has, narrowest first.
    pub fn supported() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.is_supported()).collect()
    }

    /// [`Isa::supported`]'s names, comma-separated (`"baseline, avx2"`), for messages.
    pub fn supported_names() -> String {
        Isa::supported()
            .iter()
            .map(|i| i.name())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The widest level the running CPU has.
    pub fn detected() -> Isa {
        Isa::ALL
            .into_iter()
            .rev()
            .find(|i| i.is_supported())
            .unwrap_or(Isa::Baseline)
    }

    /// The level `THROWSIM_ISA` asks for, or the detected one where it is unset: an
    /// error for a name that is not a level or a level this CPU lacks.
    pub fn from_env() -> Result<Isa, IsaError> {
        match std::env::var(ISA_ENV) {
            Err(_) => Ok(Isa::detected()),
            Ok(s) if s.is_empty() => Ok(Isa::detected()),
            Ok(s) => {
                let isa: Isa = s.parse()?;
                if isa.is_supported() {
                    Ok(isa)
                } else {
                    Err(IsaError::Unsupported(isa))
                }
            }
        }
    }

    /// The level the lane kernels run at in this process, fixed at its first call: as
    /// [`Isa::from_env`], and the detected level where that is an error (programs
    /// report the error by calling [`Isa::from_env`] themselves at start-up).
    pub fn current() -> Isa {
        static CURRENT: OnceLock<Isa> = OnceLock::new();
        *CURRENT.get_or_init(|| Isa::from_env().unwrap_or_else(|_| Isa::detected()))
    }

    /// Runs `kernel` compiled for this level.
    ///
    /// # Panics
    ///
    /// If the running CPU lacks the level (which would otherwise be undefined
    /// behaviour); [`Isa::current`] and [`Isa::detected`] only return levels it has.
    #[inline]
    pub fn run<K: Kernel>(self, kernel: K) -> K::Output {
        assert!(self.is_supported(), "{} is not supported here", self.name());
        match self {
            Isa::Baseline => kernel.run(),
            // SAFETY: the CPU has every feature these functions enable (checked above).
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { run_avx2(kernel) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { run_avx512(kernel) },
            #[cfg(not(target_arch = "x86_64"))]
            _ => unreachable!("only the baseline is supported off x86-64"),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt,sse3,ssse3,sse4.1,sse4.2")]
unsafe fn run_avx2<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(
    enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt,sse3,ssse3,sse4.1,sse4.2,avx512f,avx512bw,avx512cd,avx512dq,avx512vl"
)]
unsafe fn run_avx512<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}
