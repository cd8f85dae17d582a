//! Lane semantics: every lane function is bitwise equal to the scalar function for
//! L = 1, 2, 4, 8, and within 1 ulp of std's (an oracle that shares no code with the
//! lanes crate, so a kernel that lanes and scalars get wrong alike is caught here too);
//! operators, masks and `powi` do what they say.

use lanes::{F64s, Mask};

/// Marsaglia's xorshift64: deterministic and dependency-free.
use testkit::XorShift64 as XorShift;

/// Equal bits, or both NaN (payloads of NaNs from plain operators are unspecified).
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Distance in representable doubles (infinities included); 0 if both are NaN,
/// `u64::MAX` if one is.
fn ulps(a: f64, b: f64) -> u64 {
    if a.is_nan() || b.is_nan() {
        return if a.is_nan() && b.is_nan() {
            0
        } else {
            u64::MAX
        };
    }
    let key = |x: f64| {
        let b = x.to_bits();
        if b >> 63 == 1 {
            -((b & !(1 << 63)) as i128)
        } else {
            b as i128
        }
    };
    (key(a) - key(b)).unsigned_abs() as u64
}

/// The crate's documented accuracy against std (glibc's libm): exp and ln within 1 ulp
/// everywhere, sin and cos within 1 ulp for |x| <= 2^22 and NaN beyond.
fn check_against_std(l: usize, x: f64, exp: f64, ln: f64, sin: f64, cos: f64) {
    assert!(
        ulps(exp, x.exp()) <= 1,
        "L={l} exp({x:e}) = {exp:e}, std {:e}",
        x.exp()
    );
    assert!(
        ulps(ln, x.ln()) <= 1,
        "L={l} ln({x:e}) = {ln:e}, std {:e}",
        x.ln()
    );
    if x.abs() <= 4_194_304.0 {
        assert!(
            ulps(sin, x.sin()) <= 1,
            "L={l} sin({x:e}) = {sin:e}, std {:e}",
            x.sin()
        );
        assert!(
            ulps(cos, x.cos()) <= 1,
            "L={l} cos({x:e}) = {cos:e}, std {:e}",
            x.cos()
        );
    } else {
        assert!(sin.is_nan() && cos.is_nan(), "L={l} sin_cos({x:e})");
    }
}

const SPECIAL: [f64; 16] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    f64::MAX,
    f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    709.782_712_893_384,
    -745.133_219_101_941_1,
    1e-300,
    4_194_304.0,
    1e300,
];

/// Inputs: specials, then random points of several scales.
fn inputs() -> Vec<f64> {
    let mut r = XorShift(0x9e37_79b9_7f4a_7c15);
    let mut v = SPECIAL.to_vec();
    for &(lo, hi) in &[
        (-10.0, 10.0),
        (-750.0, 720.0),
        (-1e5, 1e5),
        (0.0, 1e-300),
        (-1.0, 1.0),
    ] {
        v.extend((0..20_000).map(|_| r.range(lo, hi)));
    }
    v.extend((0..20_000).map(|_| f64::from_bits(r.next_u64())));
    v
}

fn check_lanes<const L: usize>() {
    let xs = inputs();
    // Offset each lane's input so that every lane position sees every value.
    for start in 0..xs.len() {
        let x = F64s::<L>::from_fn(|i| xs[(start + i) % xs.len()]);
        let (s, c) = x.sin_cos();
        let (e, l, sq) = (x.exp(), x.ln(), x.sqrt());
        let (sn, cs) = (x.sin(), x.cos());
        for i in 0..L {
            let xi = x.lane(i);
            let (si, ci) = lanes::sin_cos(xi);
            assert_eq!(
                e.lane(i).to_bits(),
                lanes::exp(xi).to_bits(),
                "L={L} exp({xi:e})"
            );
            assert_eq!(
                l.lane(i).to_bits(),
                lanes::ln(xi).to_bits(),
                "L={L} ln({xi:e})"
            );
            assert_eq!(s.lane(i).to_bits(), si.to_bits(), "L={L} sin({xi:e})");
            assert_eq!(c.lane(i).to_bits(), ci.to_bits(), "L={L} cos({xi:e})");
            assert_eq!(sn.lane(i).to_bits(), si.to_bits(), "L={L} sin({xi:e})");
            assert_eq!(cs.lane(i).to_bits(), ci.to_bits(), "L={L} cos({xi:e})");
            assert!(same(sq.lane(i), xi.sqrt()), "L={L} sqrt({xi:e})");
            check_against_std(L, xi, e.lane(i), l.lane(i), s.lane(i), c.lane(i));
        }
    }
}

#[test]
fn lanes_equal_scalar_1() {
    check_lanes::<1>();
}

#[test]
fn lanes_equal_scalar_2() {
    check_lanes::<2>();
}

#[test]
fn lanes_equal_scalar_4() {
    check_lanes::<4>();
}

#[test]
fn lanes_equal_scalar_8() {
    check_lanes::<8>();
}

#[test]
fn operators_are_elementwise() {
    let a = F64s([1.5, -2.0, 3.0, 0.1]);
    let b = F64s([0.5, 4.0, -3.0, 0.2]);
    let k = 3.0;
    type BinOp = fn(f64, f64) -> f64;
    let lane_ops: [(&str, F64s<4>, BinOp); 4] = [
        ("+", a + b, |x, y| x + y),
        ("-", a - b, |x, y| x - y),
        ("*", a * b, |x, y| x * y),
        ("/", a / b, |x, y| x / y),
    ];
    for (name, got, f) in lane_ops {
        for i in 0..4 {
            assert_eq!(got.lane(i), f(a.lane(i), b.lane(i)), "a {name} b lane {i}");
        }
    }
    for i in 0..4 {
        let (x, y) = (a.lane(i), b.lane(i));
        assert_eq!((a + k).lane(i), x + k);
        assert_eq!((k + a).lane(i), k + x);
        assert_eq!((a - k).lane(i), x - k);
        assert_eq!((-1.0 + a).lane(i), -1.0 + x);
        assert_eq!((k - a).lane(i), k - x);
        assert_eq!((a * k).lane(i), x * k);
        assert_eq!((k * a).lane(i), k * x);
        assert_eq!((a / 2.0).lane(i), x / 2.0);
        assert_eq!((2.0 / a).lane(i), 2.0 / x);
        assert_eq!((-a).lane(i), -x);
        assert_eq!(a.abs().lane(i), x.abs());
        assert_eq!(a.max(b).lane(i), x.max(y));
        assert_eq!(a.min(b).lane(i), x.min(y));
    }
    assert_eq!((-F64s([0.0])).lane(0).to_bits(), (-0.0f64).to_bits());

    let mut c = a;
    c += b;
    assert_eq!(c, a + b);
    c -= b;
    assert_eq!(c, a + b - b);
    c *= b;
    assert_eq!(c, (a + b - b) * b);
    c /= b;
    assert_eq!(c, (a + b - b) * b / b);
    let mut d = a;
    d += 1.0;
    d -= 2.0;
    d *= 3.0;
    d /= 4.0;
    assert_eq!(d, (a + 1.0 - 2.0) * 3.0 / 4.0);

    let mut e = F64s::<3>::default();
    assert_eq!(e, F64s::splat(0.0));
    e.set_lane(1, 7.0);
    e[2] = 8.0;
    assert_eq!(e.to_array(), [0.0, 7.0, 8.0]);
    assert_eq!(e[1], 7.0);
    assert_eq!(F64s::<3>::from_fn(|i| i as f64).0, [0.0, 1.0, 2.0]);
    assert_eq!(F64s::<3>::LANES, 3);
}

#[test]
fn alignment_and_size() {
    assert_eq!(std::mem::align_of::<F64s<4>>(), 64);
    assert_eq!(std::mem::size_of::<F64s<1>>(), 64);
    assert_eq!(std::mem::size_of::<F64s<8>>(), 64);
    assert_eq!(std::mem::size_of::<F64s<12>>(), 128);
}

#[test]
fn comparisons_and_masks() {
    let a = F64s([1.0, 2.0, 3.0, f64::NAN]);
    let b = F64s([2.0, 2.0, 1.0, 0.0]);
    assert_eq!(a.lt(b).to_array(), [true, false, false, false]);
    assert_eq!(a.le(b).to_array(), [true, true, false, false]);
    assert_eq!(a.gt(b).to_array(), [false, false, true, false]);
    assert_eq!(a.ge(b).to_array(), [false, true, true, false]);
    assert_eq!(a.eq_lanes(b).to_array(), [false, true, false, false]);

    let m = Mask::from_array([true, false, true, false]);
    let n = Mask::from_array([true, true, false, false]);
    assert_eq!(m.and(n).to_array(), [true, false, false, false]);
    assert_eq!((m & n), m.and(n));
    assert_eq!(m.or(n).to_array(), [true, true, true, false]);
    assert_eq!((m | n), m.or(n));
    assert_eq!(m.not().to_array(), [false, true, false, true]);
    assert_eq!(!m, m.not());
    assert!(m.lane(0) && !m.lane(1));
    assert!(m.any() && !m.all());
    assert!(Mask::<4>::splat(true).all() && Mask::<4>::splat(true).any());
    assert!(!Mask::<4>::splat(false).any() && !Mask::<4>::splat(false).all());
    assert!(Mask::<4>::from_array([false, false, false, true]).any());

    // Select takes whole lanes, bit-exact, whatever the other side holds.
    let t = F64s([-0.0, f64::INFINITY, 5.0, f64::NAN]);
    let f = F64s([1.0, 2.0, f64::NAN, -7.0]);
    let s = m.select(t, f);
    assert_eq!(s.lane(0).to_bits(), (-0.0f64).to_bits());
    assert_eq!(s.lane(1), 2.0);
    assert_eq!(s.lane(2), 5.0);
    assert_eq!(s.lane(3), -7.0);
    // A typical generated branch: x < y ? sin x : cos x.
    let x = F64s([0.5, 1.5, -1.0, 2.0]);
    let y = F64s::splat(1.0);
    let (sn, cs) = x.sin_cos();
    let r = x.lt(y).select(sn, cs);
    for i in 0..4 {
        let xi = x.lane(i);
        let want = if xi < 1.0 {
            lanes::sin(xi)
        } else {
            lanes::cos(xi)
        };
        assert_eq!(r.lane(i), want);
    }
}

#[test]
fn powi_is_repeated_multiplication() {
    let mut r = XorShift(77);
    let xs = F64s::<4>::from_fn(|_| r.range(-3.0, 3.0));
    for n in -4..=6 {
        let p = xs.powi(n);
        for i in 0..4 {
            let x = xs.lane(i);
            let mut want = 1.0;
            if n != 0 {
                want = x;
                for _ in 1..n.abs() {
                    want *= x;
                }
            }
            if n < 0 {
                want = 1.0 / want;
            }
            assert_eq!(p.lane(i).to_bits(), want.to_bits(), "{x}^{n}");
            assert_eq!(lanes::powi(x, n).to_bits(), want.to_bits(), "{x}^{n}");
        }
    }
    assert_eq!(F64s::<2>::splat(0.0).powi(0).0, [1.0, 1.0]);
    assert_eq!(F64s::<2>::splat(0.0).powi(-1).0, [f64::INFINITY; 2]);
    assert_eq!(lanes::powi(2.0, 3), 8.0);
    assert_eq!(lanes::powi(2.0, -2), 0.25);
}

/// FNV-1a over the result bits of every function on `inputs()`, through `F64s<8>`.
/// The value is fixed by the algorithms alone, so a build for any target (SSE2
/// baseline, `-C target-cpu=native`, another machine) that computes different bits
/// fails here. Changing a kernel on purpose means updating `GOLDEN`.
#[test]
fn results_are_the_same_on_every_target() {
    const GOLDEN: u64 = 0x799e311e3b85f6e7;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: F64s<8>| {
        for v in x.0 {
            // NaN payloads from plain operators are unspecified (see the crate docs).
            let v = if v.is_nan() { f64::NAN } else { v };
            h = (h ^ v.to_bits()).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    let xs = inputs();
    for c in xs.chunks_exact(8) {
        let x = F64s::<8>::from_fn(|i| c[i]);
        let (s, co) = x.sin_cos();
        eat(x.exp());
        eat(x.ln());
        eat(s);
        eat(co);
        eat(x.powi(-3));
    }
    println!("checksum {h:#018x}");
    assert_eq!(h, GOLDEN, "checksum {h:#018x}");
}
