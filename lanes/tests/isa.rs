//! The instruction-set dispatch: level names, the errors of a forced level, and the lane
//! kernels giving the same bits at every level this CPU has.

use lanes::{F64s, Isa, IsaError, Kernel};

#[test]
fn level_names_parse_back_and_others_are_refused_with_the_list() {
    for isa in Isa::ALL {
        assert_eq!(isa.name().parse::<Isa>(), Ok(isa));
    }
    let e = "avx1024".parse::<Isa>().unwrap_err();
    assert_eq!(e, IsaError::Unknown("avx1024".into()));
    assert_eq!(
        e.to_string(),
        "THROWSIM_ISA=\"avx1024\" is not an instruction-set level: expected one of baseline, avx2, avx512"
    );
}

#[test]
fn the_baseline_is_always_there_and_the_detected_level_is_the_widest() {
    let levels = Isa::supported();
    assert_eq!(levels[0], Isa::Baseline);
    assert_eq!(Isa::detected(), *levels.last().unwrap());
    assert!(levels.windows(2).all(|w| w[0] < w[1]));
    if let Some(&missing) = Isa::ALL.iter().find(|i| !i.is_supported()) {
        assert!(IsaError::Unsupported(missing)
            .to_string()
            .contains("asks for a level this CPU does not have"));
    }
}

/// Every kernel of the crate over a spread of inputs, `L = 8`.
struct Everything<'a>(&'a [F64s<8>]);

impl Kernel for Everything<'_> {
    type Output = Vec<[u64; 8]>;
    #[inline(always)]
    fn run(self) -> Vec<[u64; 8]> {
        let mut out = Vec::new();
        for &x in self.0 {
            let (s, c) = x.sin_cos();
            let e = (x * 0.01).exp();
            let l = x.abs().ln();
            let m = lanes::branch!(x.lt(F64s::splat(0.0)), e * s, l / c);
            let v = (x * x + 1.0).sqrt() / (e + 2.0) - m.powi(3) + x.max(s).min(c);
            for r in [s, c, e, l, m, v] {
                out.push(r.to_array().map(f64::to_bits));
            }
        }
        out
    }
}

#[test]
fn kernels_give_the_same_bits_at_every_level_this_cpu_has() {
    let inputs: Vec<F64s<8>> = (0..400)
        .map(|k| F64s::from_fn(|l| ((k * 8 + l) as f64 - 1600.0) * 0.0137 + 1e-3 * l as f64))
        .collect();
    let baseline = Isa::Baseline.run(Everything(&inputs));
    // Each lane is also what the scalar functions give.
    for (k, x) in inputs.iter().enumerate() {
        for l in 0..8 {
            assert_eq!(baseline[6 * k][l], lanes::sin(x.lane(l)).to_bits());
            assert_eq!(
                baseline[6 * k + 2][l],
                lanes::exp(x.lane(l) * 0.01).to_bits()
            );
        }
    }
    let levels = Isa::supported();
    eprintln!("levels compared: {levels:?}");
    for isa in levels {
        let got = isa.run(Everything(&inputs));
        assert!(
            got == baseline,
            "{isa} computes other bits than the baseline"
        );
    }
}
