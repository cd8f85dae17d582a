//! The mass-matrix solve: why the generator factors M numerically (unrolled LDLᵀ shared
//! by f and every Jacobian column) rather than inverting it symbolically. This measures
//! the rejected alternative — θ̈ by Cramer's rule, ∂θ̈/∂y by differentiating it — against
//! the chosen one, in expression nodes, for chains of 2 to 4 segments.

use codegen::chain::{chain_equations, Ldlt, SegmentSyms};
use codegen::expr::{Arena, Id, Sym};

fn det(a: &mut Arena, m: &[Id], n: usize, rows: &[usize], cols: &[usize]) -> Id {
    if rows.len() == 1 {
        return m[rows[0] * n + cols[0]];
    }
    let mut terms = Vec::new();
    for (k, &c) in cols.iter().enumerate() {
        let sub_cols: Vec<usize> = cols.iter().copied().filter(|&x| x != c).collect();
        let minor = det(a, m, n, &rows[1..], &sub_cols);
        let t = a.mul(m[rows[0] * n + c], minor);
        terms.push(if k % 2 == 0 { t } else { a.neg(t) });
    }
    a.sum(terms)
}

/// (nodes of θ̈ and ∂θ̈/∂(θ, θ̇) with the LDLᵀ route, the same with Cramer's rule).
fn sizes(n: usize) -> ((usize, usize), (usize, usize)) {
    let mut a = Arena::new();
    let mut p = 0;
    let mut param = |a: &mut Arena| {
        p += 1;
        a.sym(Sym::Param(p))
    };
    let segs: Vec<SegmentSyms> = (0..n)
        .map(|_| SegmentSyms {
            mass: param(&mut a),
            length: param(&mut a),
            cm: param(&mut a),
            inertia: param(&mut a),
        })
        .collect();
    let g = param(&mut a);
    let theta: Vec<Sym> = (0..n).map(Sym::State).collect();
    let omega: Vec<Sym> = (n..2 * n).map(Sym::State).collect();
    let ch = chain_equations(&mut a, &segs, g, &theta, &omega);
    let r: Vec<Id> = (0..n)
        .map(|i| {
            let s = a.add(ch.velocity[i], ch.gravity[i]);
            a.neg(s)
        })
        .collect();
    let states: Vec<Sym> = theta.iter().chain(&omega).copied().collect();

    // Chosen: factor once, solve for θ̈ and for each Jacobian column.
    let ldlt = Ldlt::factor(&mut a, &ch.mass, n);
    let acc = ldlt.solve(&mut a, &r);
    let mut jac = Vec::new();
    for &s in &states {
        let dr = a.diff_all(&r, s);
        let dm = a.diff_all(&ch.mass, s);
        let v: Vec<Id> = (0..n)
            .map(|i| {
                let terms: Vec<Id> = (0..n).map(|j| a.mul(dm[i * n + j], acc[j])).collect();
                let t = a.sum(terms);
                a.sub(dr[i], t)
            })
            .collect();
        jac.extend(ldlt.solve(&mut a, &v));
    }
    let chosen = (a.count(&acc), a.count(&jac));

    // Rejected: θ̈_i = det(M with column i replaced by r) / det(M), differentiated.
    let idx: Vec<usize> = (0..n).collect();
    let d = det(&mut a, &ch.mass, n, &idx, &idx);
    let cramer: Vec<Id> = (0..n)
        .map(|i| {
            let mut mi = ch.mass.clone();
            for row in 0..n {
                mi[row * n + i] = r[row];
            }
            let num = det(&mut a, &mi, n, &idx, &idx);
            a.div(num, d)
        })
        .collect();
    let mut cjac = Vec::new();
    for &s in &states {
        cjac.extend(a.diff_all(&cramer, s));
    }
    let rejected = (a.count(&cramer), a.count(&cjac));
    (chosen, rejected)
}

#[test]
fn symbolic_inverse_is_larger_than_the_unrolled_factorisation() {
    for n in 2..=4 {
        let ((fa, ja), (fc, jc)) = sizes(n);
        eprintln!(
            "{n} segments: θ̈ {fa} nodes (LDLᵀ) vs {fc} (Cramer); ∂θ̈/∂y {ja} vs {jc} nodes ({:.1}x)",
            jc as f64 / ja as f64
        );
        if n >= 3 {
            assert!(
                jc > ja,
                "{n} segments: Cramer's Jacobian {jc} nodes, LDLᵀ route {ja}"
            );
        }
    }
}
