//! Emission: the intermediate [`SystemModel`] as Rust source, built with quote and
//! pretty-printed with prettyplease.
//!
//! Each function is straight-line code over its expression DAG: a node used more than
//! once (or given a domain name) is bound with `let` in topological order; a node used
//! once is written inline, so a single-use computation inside one arm of an `if` is only
//! evaluated when that arm is taken. Expressions of parameters alone are hoisted into a
//! `Derived` struct computed once per parameter set, not once per call.
//! Floating-point evaluation order is the DAG's (a + (b + c) keeps its parentheses), so
//! the emitted code computes exactly what [`crate::expr::Arena::eval`] computes.

use std::collections::{BTreeSet, HashMap};

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

use crate::expr::{Arena, Id, Node, PhaseField, Sym};
use crate::system::{ident, SystemModel};

/// Binding strength of an emitted expression, to place parentheses where Rust needs
/// them and where they keep the DAG's evaluation order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    /// `if … { } else { }`: parenthesised wherever it is an operand.
    Block,
    Add,
    Mul,
    Unary,
    Atom,
}

fn id_tok(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

fn float(x: f64) -> (TokenStream, Prec) {
    if x.is_nan() {
        (quote!(f64::NAN), Prec::Atom)
    } else if x.is_infinite() {
        if x > 0.0 {
            (quote!(f64::INFINITY), Prec::Atom)
        } else {
            (quote!(f64::NEG_INFINITY), Prec::Atom)
        }
    } else if x < 0.0 {
        let l = Literal::f64_unsuffixed(-x);
        (quote!(-#l), Prec::Unary)
    } else {
        let l = Literal::f64_unsuffixed(x);
        (quote!(#l), Prec::Atom)
    }
}

fn idx(i: usize) -> Literal {
    Literal::usize_unsuffixed(i)
}

/// Which nodes depend on the state, time or phase (the rest are parameter-only).
fn runtime_dependence(a: &Arena) -> Vec<bool> {
    let mut dep = vec![false; a.len()];
    for k in 0..a.len() {
        let id = Id(k as u32);
        dep[k] = match a.node(id) {
            Node::Const(_) => false,
            Node::Sym(Sym::Param(_)) => false,
            Node::Sym(_) | Node::Active(_) => true,
            _ => a.children(id).iter().any(|c| dep[c.0 as usize]),
        };
    }
    dep
}

fn is_leaf(n: Node) -> bool {
    matches!(n, Node::Const(_) | Node::Sym(_) | Node::Active(_))
}

/// Writes the code of one function body.
struct Body<'a> {
    a: &'a Arena,
    params: &'a [String],
    /// Hoisted parameter-only nodes: `d.<field>`.
    hoisted: &'a HashMap<Id, String>,
    /// Whether parameter-only nodes are hoisted (false inside `Derived::new` itself).
    use_hoisted: bool,
    /// Lane code: `Some(dep)`, where `dep[k]` says node k differs between lanes (it
    /// depends on state, time or phase) and is an `F64s<L>` (a `Mask<L>` if boolean);
    /// parameter-only nodes stay `f64`, shared by all lanes. `None`: scalar code.
    lanes: Option<&'a [bool]>,
    bound: HashMap<Id, Ident>,
}

impl Body<'_> {
    fn leaf(&self, n: Node) -> TokenStream {
        match n {
            Node::Sym(Sym::Time) => quote!(t),
            Node::Sym(Sym::State(i)) => {
                let i = idx(i);
                quote!(y[#i])
            }
            Node::Sym(Sym::Param(i)) => {
                let f = id_tok(&self.params[i]);
                quote!(p.#f)
            }
            Node::Sym(Sym::Phase(m, f)) => {
                let m = idx(m);
                let f = id_tok(match f {
                    PhaseField::Base => "base",
                    PhaseField::Amp => "amp",
                    PhaseField::T0 => "t0_s",
                    PhaseField::Tau => "tau_s",
                });
                quote!(ph[#m].#f)
            }
            Node::Sym(Sym::Temp(i)) => {
                let v = id_tok(&format!("tmp{i}"));
                quote!(#v)
            }
            Node::Active(m) => {
                let m = idx(m);
                quote!(ph[#m].active)
            }
            _ => unreachable!("not a leaf"),
        }
    }

    fn hoisted_here(&self, id: Id) -> Option<&String> {
        if self.use_hoisted {
            self.hoisted.get(&id)
        } else {
            None
        }
    }

    /// Whether `id` is a per-lane value in lane code.
    fn per_lane(&self, id: Id) -> bool {
        self.lanes.is_some_and(|dep| dep[id.0 as usize])
    }

    /// `id` as a lane vector: per-lane values as they are, shared ones splatted.
    fn lane_operand(&self, id: Id) -> TokenStream {
        if self.lanes.is_none() || self.per_lane(id) {
            self.expr(id).0
        } else {
            let (v, _) = self.expr(id);
            quote!(F64s::<L>::splat(#v))
        }
    }

    /// `id` as an operand that must bind at least as tightly as `min`.
    fn operand(&self, id: Id, min: Prec) -> TokenStream {
        let (t, p) = self.expr(id);
        if p < min {
            quote!((#t))
        } else {
            t
        }
    }

    fn expr(&self, id: Id) -> (TokenStream, Prec) {
        if let Some(v) = self.bound.get(&id) {
            return (quote!(#v), Prec::Atom);
        }
        if let Some(f) = self.hoisted_here(id) {
            let f = id_tok(f);
            return (quote!(d.#f), Prec::Atom);
        }
        let a = self.a;
        match a.node(id) {
            Node::Const(b) => float(f64::from_bits(b)),
            n @ (Node::Sym(_) | Node::Active(_)) => (self.leaf(n), Prec::Atom),
            Node::Add(x, y) => {
                // x + (−z) is written x − z; the right operand keeps its parentheses so
                // the sum is evaluated in the DAG's order.
                let (x, y) = match (a.node(x), a.node(y)) {
                    (_, Node::Neg(_)) => (x, y),
                    (Node::Neg(_), _) => (y, x),
                    _ => (x, y),
                };
                let l = self.operand(x, Prec::Add);
                if let Node::Neg(z) = a.node(y) {
                    if !self.bound.contains_key(&y) && self.hoisted_here(y).is_none() {
                        let r = self.operand(z, Prec::Mul);
                        return (quote!(#l - #r), Prec::Add);
                    }
                }
                let r = self.operand(y, Prec::Mul);
                (quote!(#l + #r), Prec::Add)
            }
            Node::Mul(x, y) => {
                let l = self.operand(x, Prec::Mul);
                let r = self.operand(y, Prec::Unary);
                (quote!(#l * #r), Prec::Mul)
            }
            Node::Div(x, y) => {
                let l = self.operand(x, Prec::Mul);
                let r = self.operand(y, Prec::Unary);
                (quote!(#l / #r), Prec::Mul)
            }
            Node::Neg(x) => {
                let v = self.operand(x, Prec::Unary);
                (quote!(-#v), Prec::Unary)
            }
            Node::Powi(x, n) => {
                let n = Literal::i32_unsuffixed(n);
                if self.per_lane(x) {
                    let v = self.operand(x, Prec::Atom);
                    (quote!(#v.powi(#n)), Prec::Atom)
                } else {
                    let (v, _) = self.expr(x);
                    (quote!(lanes::powi(#v, #n)), Prec::Atom)
                }
            }
            Node::Sin(x) => self.function(x, "sin"),
            Node::Cos(x) => self.function(x, "cos"),
            Node::Exp(x) => self.function(x, "exp"),
            Node::Ln(x) => self.function(x, "ln"),
            Node::Sqrt(x) => {
                // IEEE-exact, so std's is the same in every lane.
                let v = self.operand(x, Prec::Atom);
                (quote!(#v.sqrt()), Prec::Atom)
            }
            Node::Less(x, y) if self.per_lane(id) => {
                let l = self.lane_operand(x);
                let r = self.lane_operand(y);
                (quote!(F64s::lt(#l, #r)), Prec::Atom)
            }
            Node::Less(x, y) => {
                let l = self.operand(x, Prec::Add);
                let r = self.operand(y, Prec::Add);
                (quote!(#l < #r), Prec::Block)
            }
            // Lanes take different branches, so lane code evaluates both arms and blends;
            // the value selected is computed exactly as the scalar `if` computes it.
            Node::Select(c, x, y) if self.per_lane(c) => {
                let (c, _) = self.expr(c);
                let x = self.lane_operand(x);
                let y = self.lane_operand(y);
                (quote!(Mask::select(#c, #x, #y)), Prec::Atom)
            }
            Node::Select(c, x, y) if self.per_lane(id) => {
                let (c, _) = self.expr(c);
                let x = self.lane_operand(x);
                let y = self.lane_operand(y);
                (quote!(if #c { #x } else { #y }), Prec::Block)
            }
            Node::Select(c, x, y) => {
                let (c, _) = self.expr(c);
                let (x, _) = self.expr(x);
                let (y, _) = self.expr(y);
                (quote!(if #c { #x } else { #y }), Prec::Block)
            }
        }
    }

    /// A transcendental function: the `lanes` crate's, on `f64` and on lanes alike, so
    /// that scalar and lane code (and [`Arena::eval`]) agree bit for bit.
    fn function(&self, x: Id, name: &str) -> (TokenStream, Prec) {
        let m = id_tok(name);
        if self.per_lane(x) {
            let v = self.operand(x, Prec::Atom);
            (quote!(#v.#m()), Prec::Atom)
        } else {
            let (v, _) = self.expr(x);
            (quote!(lanes::#m(#v)), Prec::Atom)
        }
    }

    /// `let` bindings for every node of `roots` that is shared or named, in order.
    fn bindings(&mut self, roots: &[Id]) -> TokenStream {
        let a = self.a;
        // Walk from the roots, stopping at hoisted nodes.
        let mut uses: HashMap<Id, usize> = HashMap::new();
        let mut order: BTreeSet<Id> = BTreeSet::new();
        let mut stack: Vec<Id> = roots.to_vec();
        for &r in roots {
            *uses.entry(r).or_default() += 1;
        }
        while let Some(id) = stack.pop() {
            if !order.insert(id) {
                continue;
            }
            if self.hoisted_here(id).is_some() {
                continue;
            }
            for c in a.children(id) {
                *uses.entry(c).or_default() += 1;
                stack.push(c);
            }
        }
        let mut names_taken: BTreeSet<String> = self.params.iter().cloned().collect();
        for n in ["t", "y", "p", "d", "ph", "dy", "jac", "dfdt", "out"] {
            names_taken.insert(n.to_string());
        }
        let mut out = TokenStream::new();
        let mut unnamed = 0usize;
        // sin x and cos x both needed: one `sin_cos` call binds the pair.
        let partner = |n: Node| match n {
            Node::Sin(x) => Some((x, true)),
            Node::Cos(x) => Some((x, false)),
            _ => None,
        };
        let mut pairs: HashMap<Id, (Id, Id)> = HashMap::new();
        for &id in &order {
            if let Some((x, is_sin)) = partner(a.node(id)) {
                let other = order.iter().copied().find(|&o| {
                    partner(a.node(o)) == Some((x, !is_sin)) && self.hoisted_here(o).is_none()
                });
                if let (Some(o), None) = (other, self.hoisted_here(id)) {
                    let (s, c) = if is_sin { (id, o) } else { (o, id) };
                    pairs.insert(s, (s, c));
                    pairs.insert(c, (s, c));
                }
            }
        }
        for &id in &order {
            let n = a.node(id);
            if is_leaf(n) || self.hoisted_here(id).is_some() {
                continue;
            }
            if let Some(&(sn, cs)) = pairs.get(&id) {
                if self.bound.contains_key(&id) {
                    continue;
                }
                let x = match a.node(sn) {
                    Node::Sin(x) => x,
                    _ => unreachable!("paired with a sine"),
                };
                let call = if self.per_lane(x) {
                    let v = self.operand(x, Prec::Atom);
                    quote!(#v.sin_cos())
                } else {
                    let (v, _) = self.expr(x);
                    quote!(lanes::sin_cos(#v))
                };
                unnamed += 1;
                let (vs, vc) = (
                    id_tok(&format!("s{unnamed}")),
                    id_tok(&format!("c{unnamed}")),
                );
                out.extend(quote!(let (#vs, #vc) = #call;));
                self.bound.insert(sn, vs);
                self.bound.insert(cs, vc);
                continue;
            }
            let shared = uses.get(&id).copied().unwrap_or(0) >= 2;
            let named = a.name_of(id).is_some();
            if !(shared || (named && !matches!(n, Node::Less(..)))) {
                continue;
            }
            let base = match a.name_of(id) {
                Some(s) => ident(s),
                None => {
                    unnamed += 1;
                    format!("t{unnamed}")
                }
            };
            let mut name = base.clone();
            let mut k = 2;
            while !names_taken.insert(name.clone()) {
                name = format!("{base}_{k}");
                k += 1;
            }
            let (e, _) = self.expr(id);
            let v = id_tok(&name);
            out.extend(quote!(let #v = #e;));
            self.bound.insert(id, v);
        }
        out
    }
}

/// The parameter-only nodes that runtime code reads: the maximal ones below a node that
/// depends on state, time or phase (or that are themselves outputs).
fn hoistable(a: &Arena, roots: &[Id], dep: &[bool]) -> Vec<Id> {
    let mut found = BTreeSet::new();
    let mut seen = vec![false; a.len()];
    let mut stack = roots.to_vec();
    while let Some(id) = stack.pop() {
        if std::mem::replace(&mut seen[id.0 as usize], true) {
            continue;
        }
        if !dep[id.0 as usize] {
            if !is_leaf(a.node(id)) {
                found.insert(id);
            }
            continue;
        }
        stack.extend(a.children(id));
    }
    found.into_iter().collect()
}

/// The whole generated module as tokens.
pub fn emit(sys: &SystemModel) -> TokenStream {
    let a = &sys.arena;
    let n = sys.n_joints;
    let nm = sys.n_muscles;
    let dim = sys.dim();
    let params: Vec<String> = sys.params.iter().map(|p| p.ident.clone()).collect();
    let dep = runtime_dependence(a);

    let mut all_roots: Vec<Id> = Vec::new();
    all_roots.extend(&sys.rhs);
    all_roots.extend(&sys.jacobian);
    all_roots.extend(&sys.time_derivative);
    all_roots.extend(&sys.joint_torque);
    all_roots.extend(&sys.joint_acceleration);
    for m in &sys.muscles {
        all_roots.extend([
            m.activation,
            m.sec_torque,
            m.pec_torque,
            m.total_torque,
            m.isometric_torque,
            m.cc_velocity,
        ]);
    }
    all_roots.extend([sys.kinetic, sys.potential]);
    let hoist_ids = hoistable(a, &all_roots, &dep);
    let mut hoisted: HashMap<Id, String> = HashMap::new();
    let mut taken: BTreeSet<String> = BTreeSet::new();
    for (k, &id) in hoist_ids.iter().enumerate() {
        let base = a.name_of(id).map(ident).unwrap_or_else(|| format!("c{k}"));
        let mut name = base.clone();
        let mut j = 2;
        while !taken.insert(name.clone()) {
            name = format!("{base}_{j}");
            j += 1;
        }
        hoisted.insert(id, name);
    }

    let body = |use_hoisted: bool| Body {
        a,
        params: &params,
        hoisted: &hoisted,
        use_hoisted,
        lanes: None,
        bound: HashMap::new(),
    };
    let lane_body = || Body {
        lanes: Some(&dep),
        ..body(true)
    };

    // Derived::new
    let mut b = body(false);
    let derived_lets = b.bindings(&hoist_ids);
    let derived_fields: Vec<Ident> = hoist_ids.iter().map(|id| id_tok(&hoisted[id])).collect();
    let derived_values: Vec<TokenStream> = hoist_ids.iter().map(|&id| b.expr(id).0).collect();

    // rhs
    let mut b = body(true);
    let rhs_lets = b.bindings(&sys.rhs);
    let rhs_assign: Vec<TokenStream> = sys
        .rhs
        .iter()
        .enumerate()
        .map(|(i, &id)| {
            let i = idx(i);
            let (e, _) = b.expr(id);
            quote!(dy[#i] = #e;)
        })
        .collect();

    // jacobian: only the structurally non-zero entries are written.
    let nonzero: Vec<(usize, Id)> = sys
        .jacobian
        .iter()
        .enumerate()
        .filter(|(_, &id)| a.constant(id) != Some(0.0))
        .map(|(k, &id)| (k, id))
        .collect();
    let jac_roots: Vec<Id> = nonzero.iter().map(|&(_, id)| id).collect();
    let mut b = body(true);
    let jac_lets = b.bindings(&jac_roots);
    let jac_assign: Vec<TokenStream> = nonzero
        .iter()
        .map(|&(k, id)| {
            let k = idx(k);
            let (e, _) = b.expr(id);
            quote!(jac[#k] = #e;)
        })
        .collect();
    let jac_nonzeros = nonzero.len();

    // time derivative
    let mut b = body(true);
    let dt_lets = b.bindings(&sys.time_derivative);
    let dt_assign: Vec<TokenStream> = sys
        .time_derivative
        .iter()
        .enumerate()
        .filter(|(_, &id)| a.constant(id) != Some(0.0))
        .map(|(i, &id)| {
            let i = idx(i);
            let (e, _) = b.expr(id);
            quote!(dfdt[#i] = #e;)
        })
        .collect();

    // The same three functions over lanes of throws (see `Body::lanes`).
    let mut b = lane_body();
    let rhs_lanes_lets = b.bindings(&sys.rhs);
    let rhs_lanes_assign: Vec<TokenStream> = sys
        .rhs
        .iter()
        .enumerate()
        .map(|(i, &id)| {
            let i = idx(i);
            let e = b.lane_operand(id);
            quote!(dy[#i] = (#e).0;)
        })
        .collect();
    let mut b = lane_body();
    let jac_lanes_lets = b.bindings(&jac_roots);
    let jac_lanes_assign: Vec<TokenStream> = nonzero
        .iter()
        .map(|&(k, id)| {
            let (i, j) = (idx(k % dim), idx(k / dim));
            let e = b.lane_operand(id);
            quote!(jac[#j][#i] = (#e).0;)
        })
        .collect();
    let mut b = lane_body();
    let dt_lanes_lets = b.bindings(&sys.time_derivative);
    let dt_lanes_assign: Vec<TokenStream> = sys
        .time_derivative
        .iter()
        .enumerate()
        .filter(|(_, &id)| a.constant(id) != Some(0.0))
        .map(|(i, &id)| {
            let i = idx(i);
            let e = b.lane_operand(id);
            quote!(dfdt[#i] = (#e).0;)
        })
        .collect();

    // outputs
    let mut out_roots = Vec::new();
    out_roots.extend(&sys.joint_torque);
    out_roots.extend(&sys.joint_acceleration);
    for m in &sys.muscles {
        out_roots.extend([
            m.activation,
            m.sec_torque,
            m.pec_torque,
            m.total_torque,
            m.isometric_torque,
            m.cc_velocity,
        ]);
    }
    let mut b = body(true);
    let out_lets = b.bindings(&out_roots);
    let list = |b: &Body, ids: &mut dyn Iterator<Item = Id>| -> Vec<TokenStream> {
        ids.map(|id| b.expr(id).0).collect()
    };
    let o_joint_torque = list(&b, &mut sys.joint_torque.iter().copied());
    let o_accel = list(&b, &mut sys.joint_acceleration.iter().copied());
    let o_act = list(&b, &mut sys.muscles.iter().map(|m| m.activation));
    let o_sec = list(&b, &mut sys.muscles.iter().map(|m| m.sec_torque));
    let o_pec = list(&b, &mut sys.muscles.iter().map(|m| m.pec_torque));
    let o_total = list(&b, &mut sys.muscles.iter().map(|m| m.total_torque));
    let o_mh = list(&b, &mut sys.muscles.iter().map(|m| m.isometric_torque));
    let o_cc = list(&b, &mut sys.muscles.iter().map(|m| m.cc_velocity));

    // Muscle torques alone: what the limit checks read at every sample, without the
    // accelerations and the rest of the outputs.
    let torque_roots: Vec<Id> = sys.muscles.iter().map(|m| m.total_torque).collect();
    let mut b = body(true);
    let tq_lets = b.bindings(&torque_roots);
    let o_tq = list(&b, &mut torque_roots.iter().copied());
    let mut b = lane_body();
    let tq_lanes_lets = b.bindings(&torque_roots);
    let tq_lanes_assign: Vec<TokenStream> = torque_roots
        .iter()
        .enumerate()
        .map(|(m, &id)| {
            let (m, e) = (idx(m), b.lane_operand(id));
            quote!(torque_nm[#m] = (#e).0;)
        })
        .collect();

    // energy
    let mut b = body(true);
    let e_lets = b.bindings(&[sys.kinetic, sys.potential]);
    let e_kin = b.expr(sys.kinetic).0;
    let e_pot = b.expr(sys.potential).0;

    // Params
    let p_fields: Vec<Ident> = params.iter().map(|s| id_tok(s)).collect();
    let p_docs: Vec<&str> = sys.params.iter().map(|p| p.doc.as_str()).collect();
    let p_defaults: Vec<TokenStream> = sys.params.iter().map(|p| float(p.default).0).collect();
    let p_sources: Vec<TokenStream> = sys
        .params
        .iter()
        .map(|p| {
            p.source
                .parse::<TokenStream>()
                .expect("parameter sources are Rust paths")
        })
        .collect();

    let joint_names = &sys.joint_names;
    let muscle_names = &sys.muscle_names;
    let muscle_joint: Vec<Literal> = sys.muscle_joint.iter().map(|&j| idx(j)).collect();
    let muscle_sign: Vec<TokenStream> = sys.muscle_sign.iter().map(|&s| float(s).0).collect();
    let structure = &sys.structure;
    let spec_name = &sys.spec_name;
    let n_l = idx(n);
    let nm_l = idx(nm);
    let dim_l = idx(dim);
    let nnz = idx(jac_nonzeros);
    let unused_t = if sys
        .time_derivative
        .iter()
        .all(|&id| a.constant(id) == Some(0.0))
    {
        quote!(let _ = (t, y, ph);)
    } else {
        quote!()
    };

    quote! {
        /// Number of joints (and segments).
        pub const N_JOINTS: usize = #n_l;
        /// Number of muscles.
        pub const N_MUSCLES: usize = #nm_l;
        /// State size: joint angles, joint velocities, CC angles.
        pub const DIM: usize = #dim_l;
        /// Structurally non-zero entries of ∂f/∂y.
        pub const JACOBIAN_NONZEROS: usize = #nnz;
        /// The spec's name.
        pub const SPEC_NAME: &str = #spec_name;
        /// What shaped this code; a spec with another structure needs a rebuild.
        pub const STRUCTURE: &str = #structure;
        pub const JOINT_NAMES: [&str; N_JOINTS] = [#(#joint_names),*];
        pub const MUSCLE_NAMES: [&str; N_MUSCLES] = [#(#muscle_names),*];
        /// Joint index of each muscle.
        pub const MUSCLE_JOINT: [usize; N_MUSCLES] = [#(#muscle_joint),*];
        /// +1 agonist, −1 antagonist.
        pub const MUSCLE_SIGN: [f64; N_MUSCLES] = [#(#muscle_sign),*];

        /// Every number the equations read, in SI units. `Default` is the spec's values.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Params {
            #(#[doc = #p_docs] pub #p_fields: f64,)*
        }

        impl Default for Params {
            fn default() -> Self {
                Params { #(#p_fields: #p_defaults,)* }
            }
        }

        impl Params {
            /// The numbers of a validated model of this structure.
            pub fn from_model(m: &model_spec::Model) -> Self {
                Params { #(#p_fields: #p_sources,)* }
            }
        }

        /// Parameter-only subexpressions, computed once per parameter set.
        #[derive(Debug, Clone, PartialEq)]
        struct Derived {
            #(#derived_fields: f64,)*
        }

        impl Derived {
            #[allow(clippy::let_and_return, unused_variables)]
            fn new(p: &Params) -> Self {
                #derived_lets
                Derived { #(#derived_fields: #derived_values,)* }
            }
        }

        /// Per-muscle and per-joint quantities at one instant, for the analyses.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Outputs {
            /// Net muscle torque on each joint (N·m).
            pub joint_muscle_torque_nm: [f64; N_JOINTS],
            /// θ̈ (rad/s²).
            pub joint_acceleration_rad_s2: [f64; N_JOINTS],
            /// ACT (0..1).
            pub activation: [f64; N_MUSCLES],
            /// SEC torque = CC torque (N·m, muscle's action frame).
            pub sec_torque_nm: [f64; N_MUSCLES],
            /// PEC torque (N·m, action frame).
            pub pec_torque_nm: [f64; N_MUSCLES],
            /// SEC + PEC (N·m, action frame).
            pub muscle_torque_nm: [f64; N_MUSCLES],
            /// Isometric capability MH (N·m).
            pub isometric_torque_nm: [f64; N_MUSCLES],
            /// CC velocity (rad/s, shortening positive).
            pub cc_velocity_rad_s: [f64; N_MUSCLES],
        }

        /// The generated equations of motion of the arm.
        #[derive(Debug, Clone, PartialEq)]
        pub struct Arm {
            p: Params,
            d: Derived,
        }

        #[allow(
            clippy::neg_multiply,
            clippy::needless_late_init,
            clippy::let_and_return,
            clippy::excessive_precision,
            clippy::unnecessary_cast,
            clippy::approx_constant,
            unused_variables,
            unused_parens
        )]
        impl Arm {
            pub fn new(p: Params) -> Self {
                let d = Derived::new(&p);
                Arm { p, d }
            }

            pub fn params(&self) -> &Params {
                &self.p
            }

            /// dy = f(t, y): t in s, y = (θ rad, θ̇ rad/s, c rad).
            #[inline]
            pub fn rhs(&self, t: f64, y: &[f64; DIM], ph: &[MusclePhase; N_MUSCLES], dy: &mut [f64; DIM]) {
                let (p, d) = (&self.p, &self.d);
                #rhs_lets
                #(#rhs_assign)*
            }

            /// ∂f/∂y, column-major: `jac[i + j * DIM]` = ∂f_i/∂y_j.
            #[inline]
            pub fn jacobian(&self, t: f64, y: &[f64; DIM], ph: &[MusclePhase; N_MUSCLES], jac: &mut [f64; DIM * DIM]) {
                let (p, d) = (&self.p, &self.d);
                *jac = [0.0; DIM * DIM];
                #jac_lets
                #(#jac_assign)*
            }

            /// ∂f/∂t.
            #[inline]
            pub fn time_derivative(&self, t: f64, y: &[f64; DIM], ph: &[MusclePhase; N_MUSCLES], dfdt: &mut [f64; DIM]) {
                let (p, d) = (&self.p, &self.d);
                *dfdt = [0.0; DIM];
                #unused_t
                #dt_lets
                #(#dt_assign)*
            }

            /// [`Arm::rhs`] for `L` throws at once: lane l of every argument is one throw
            /// (same parameters, its own t in s, state and phases). Arrays are lane-minor:
            /// `y[k][l]` is state k of throw l, as `rosenbrock::lanes` stores them.
            #[inline]
            pub fn rhs_lanes<const L: usize>(&self, t: &[f64; L], y: &[[f64; L]; DIM], ph: &[MusclePhaseLanes<L>; N_MUSCLES], dy: &mut [[f64; L]; DIM]) {
                let (p, d) = (&self.p, &self.d);
                let t = F64s(*t);
                let y: [F64s<L>; DIM] = std::array::from_fn(|k| F64s(y[k]));
                #rhs_lanes_lets
                #(#rhs_lanes_assign)*
            }

            /// [`Arm::jacobian`] for `L` throws at once: `jac[j][i][l]` = ∂f_i/∂y_j of
            /// throw l. Only the structurally non-zero entries are written: `jac` must
            /// arrive zeroed.
            #[inline]
            pub fn jacobian_lanes<const L: usize>(&self, t: &[f64; L], y: &[[f64; L]; DIM], ph: &[MusclePhaseLanes<L>; N_MUSCLES], jac: &mut [[[f64; L]; DIM]; DIM]) {
                let (p, d) = (&self.p, &self.d);
                let t = F64s(*t);
                let y: [F64s<L>; DIM] = std::array::from_fn(|k| F64s(y[k]));
                #jac_lanes_lets
                #(#jac_lanes_assign)*
            }

            /// [`Arm::time_derivative`] for `L` throws at once; `dfdt` must arrive zeroed.
            #[inline]
            pub fn time_derivative_lanes<const L: usize>(&self, t: &[f64; L], y: &[[f64; L]; DIM], ph: &[MusclePhaseLanes<L>; N_MUSCLES], dfdt: &mut [[f64; L]; DIM]) {
                let (p, d) = (&self.p, &self.d);
                let t = F64s(*t);
                let y: [F64s<L>; DIM] = std::array::from_fn(|k| F64s(y[k]));
                #unused_t
                #dt_lanes_lets
                #(#dt_lanes_assign)*
            }

            /// Muscle and joint quantities at (t, y).
            pub fn outputs(&self, t: f64, y: &[f64; DIM], ph: &[MusclePhase; N_MUSCLES]) -> Outputs {
                let (p, d) = (&self.p, &self.d);
                #out_lets
                Outputs {
                    joint_muscle_torque_nm: [#(#o_joint_torque),*],
                    joint_acceleration_rad_s2: [#(#o_accel),*],
                    activation: [#(#o_act),*],
                    sec_torque_nm: [#(#o_sec),*],
                    pec_torque_nm: [#(#o_pec),*],
                    muscle_torque_nm: [#(#o_total),*],
                    isometric_torque_nm: [#(#o_mh),*],
                    cc_velocity_rad_s: [#(#o_cc),*],
                }
            }

            /// Each muscle's SEC + PEC torque (N·m, action frame) at (t, y): the
            /// `muscle_torque_nm` of [`Arm::outputs`], for less work.
            pub fn muscle_torques(&self, t: f64, y: &[f64; DIM], ph: &[MusclePhase; N_MUSCLES]) -> [f64; N_MUSCLES] {
                let (p, d) = (&self.p, &self.d);
                #tq_lets
                [#(#o_tq),*]
            }

            /// [`Arm::muscle_torques`] at `L` instants (or throws) at once:
            /// `torque_nm[m][l]` (N·m) at (t[l], y[·][l]) with the phases of lane l.
            #[inline]
            pub fn muscle_torques_lanes<const L: usize>(&self, t: &[f64; L], y: &[[f64; L]; DIM], ph: &[MusclePhaseLanes<L>; N_MUSCLES], torque_nm: &mut [[f64; L]; N_MUSCLES]) {
                let (p, d) = (&self.p, &self.d);
                let t = F64s(*t);
                let y: [F64s<L>; DIM] = std::array::from_fn(|k| F64s(y[k]));
                #tq_lanes_lets
                #(#tq_lanes_assign)*
            }

            /// (kinetic, potential) energy of the chain (J); potential is zero at
            /// shoulder height.
            pub fn energy(&self, y: &[f64; DIM]) -> (f64, f64) {
                let (p, d) = (&self.p, &self.d);
                #e_lets
                (#e_kin, #e_pot)
            }
        }
    }
}
