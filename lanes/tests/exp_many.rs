//! `Real::exp_many` gives the bits of `exp` one at a time, for one throw (`f64`, packed
//! into vectors) and for lanes (each exp skipped where no lane wants it).

use lanes::{Bool, F64s, Mask, Real, EXP_MANY_WIDTH};

/// Arguments across exp's range, its clamps and NaN, in a count that leaves a partial
/// last vector.
fn arguments<const K: usize>() -> [f64; K] {
    std::array::from_fn(|k| match k % 7 {
        0 => -0.37 * k as f64,
        1 => 1e-3 * k as f64,
        2 => 700.0 + k as f64,
        3 => -745.0 - k as f64,
        4 => f64::NAN,
        5 => -(k as f64).powi(2) / 13.0,
        _ => 0.0,
    })
}

#[test]
fn one_throw_packs_and_matches_exp_bit_for_bit() {
    const K: usize = 2 * EXP_MANY_WIDTH + 3;
    let x = arguments::<K>();
    let got = <f64 as Real>::exp_many(x, [false; K]);
    for k in 0..K {
        let want = <f64 as Real>::exp(x[k]);
        assert_eq!(
            got[k].to_bits(),
            want.to_bits(),
            "k = {k}, x = {}: got {} expected {}",
            x[k],
            got[k],
            want
        );
    }
}

#[test]
fn lanes_compute_what_some_lane_wants() {
    const K: usize = 5;
    let x: [F64s<4>; K] =
        std::array::from_fn(|k| F64s::from_fn(|l| 0.25 * (k * 4 + l) as f64 - 2.0));
    let wanted: [Mask<4>; K] = std::array::from_fn(|k| Mask::from_fn(|l| k % 2 == 0 && l == k % 4));
    let got = <F64s<4> as Real>::exp_many(x, wanted);
    for k in 0..K {
        let want = if wanted[k].any() {
            <F64s<4> as Real>::exp(x[k])
        } else {
            x[k]
        };
        for l in 0..4 {
            assert_eq!(
                got[k].lane(l).to_bits(),
                want.lane(l).to_bits(),
                "k = {k}, lane {l}"
            );
        }
    }
}
