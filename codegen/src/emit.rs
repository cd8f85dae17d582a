//! Emission: the intermediate [`SystemModel`] as Rust source, built with quote and
//! pretty-printed with prettyplease.
//!
//! Every function is emitted once, generic over the number type `R: lanes::Real`: with
//! `R = f64` it evaluates one throw, with `R = lanes::F64s<L>` it evaluates `L` throws
//! in SIMD lanes, and lane by lane both compute the same bits. A node that depends on
//! the state, the time or the muscle phases has type `R`; a node of parameters alone is
//! a number of the parameters' type `S` shared by all lanes (hoisted into `Derived`,
//! computed once per parameter set, when runtime code reads it): `f64` to simulate, a
//! `lanes::Dual` to differentiate with respect to the parameters (`Arm<Dual<P>>`). A branch on a per-lane condition is `lanes::branch!(c, a,
//! b)`: a plain `if` for `f64` (only the branch taken is evaluated); for lanes only the
//! branch every lane takes, or both blended where lanes differ. It takes no closures,
//! so that the hot functions (`#[inline(always)]`) compile as one body at whatever
//! instruction set their caller has (`lanes::Isa::run`). Between two values already at
//! hand it is `R::select(c, a, b)`.
//!
//! Each function is straight-line code over its expression DAG: a node used more than
//! once (or given a domain name) is bound with `let` in topological order; a node used
//! once is written inline, so a single-use computation inside one arm of a select is
//! only evaluated when that arm is taken. Floating-point evaluation order is the DAG's
//! (a + (b + c) keeps its parentheses), so the emitted code computes exactly what
//! [`crate::expr::Arena::eval`] computes.
//!
//! The functions are described by a table (`functions`): name, doc, inputs, where the
//! values go (`Sink`) and the expressions. One emitter writes them all.

use std::collections::{BTreeSet, HashMap};

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

use crate::expr::{Arena, Id, Node, PhaseField, Sym};
use crate::system::{ident, SystemModel};

/// The runtime's type for one muscle's activation phase within a piece (fields
/// `active`, `base`, `amp`, `t0_s`, `tau_s`), generic over the number type. The
/// generated code is included into the runtime crate, so `crate::` is absolute there.
const PHASE_TYPE: &str = "crate::model::schedule::MusclePhase";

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

/// A doc attribute that prettyplease prints as `/// text` (with the space).
fn doc(text: &str) -> TokenStream {
    let lines: Vec<String> = text.lines().map(|l| format!(" {l}")).collect();
    quote!(#(#[doc = #lines])*)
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

/// Distinct upper-case constant names for `names` (a suffix resolves collisions).
fn constant_names(prefix: &str, names: &[String], taken: &mut BTreeSet<String>) -> Vec<String> {
    names
        .iter()
        .map(|n| {
            let base = format!(
                "{prefix}{}",
                ident(n).trim_start_matches('_').to_uppercase()
            );
            let mut name = base.clone();
            let mut k = 2;
            while !taken.insert(name.clone()) {
                name = format!("{base}_{k}");
                k += 1;
            }
            name
        })
        .collect()
}

/// The names generated code indexes by: states, muscles, Jacobian entries.
struct Names {
    /// Per state: `ANGLE_SHOULDER`, `VELOCITY_SHOULDER`, `CC_SE`.
    state: Vec<Ident>,
    /// Per muscle: `SE`.
    muscle: Vec<Ident>,
}

impl Names {
    fn new(sys: &SystemModel) -> Self {
        // The module's other constants are taken.
        let mut taken: BTreeSet<String> = [
            "N_JOINTS",
            "N_MUSCLES",
            "DIM",
            "JACOBIAN_NONZEROS",
            "SPEC_NAME",
            "STRUCTURE",
            "JOINT_NAMES",
            "MUSCLE_NAMES",
            "MUSCLE_JOINT",
            "MUSCLE_SIGN",
        ]
        .map(String::from)
        .into();
        let mut state = constant_names("ANGLE_", &sys.joint_names, &mut taken);
        state.extend(constant_names("VELOCITY_", &sys.joint_names, &mut taken));
        state.extend(constant_names("CC_", &sys.muscle_names, &mut taken));
        let muscle = constant_names("", &sys.muscle_names, &mut taken);
        Names {
            state: state.iter().map(|s| id_tok(s)).collect(),
            muscle: muscle.iter().map(|s| id_tok(s)).collect(),
        }
    }

    /// `JAC_<row>_BY_<column>`: the index of ∂f_row/∂y_column.
    fn jacobian_entry(&self, row: usize, column: usize) -> Ident {
        id_tok(&format!(
            "JAC_{}_BY_{}",
            self.state[row], self.state[column]
        ))
    }
}

/// Where a generated function puts its values.
enum Sink {
    /// `out[INDEX] = value` for the listed entries only: the caller passes `out` zeroed
    /// (a Jacobian writes its structural non-zeros, a time derivative its non-zeros).
    Entries {
        out: &'static str,
        ty: TokenStream,
        entries: Vec<(Ident, Id)>,
    },
    /// Returns `Outputs<R>`, one array of values per field.
    Outputs(Vec<(&'static str, Vec<Id>)>),
    /// Returns a tuple of values.
    Tuple { ty: TokenStream, values: Vec<Id> },
    /// Several `Entries` sinks filled by one body, so that what they share (the muscles'
    /// kinematics, exps and force curves) is computed once: one argument each, in order.
    Several(Vec<Sink>),
}

impl Sink {
    fn roots(&self) -> Vec<Id> {
        match self {
            Sink::Entries { entries, .. } => entries.iter().map(|e| e.1).collect(),
            Sink::Outputs(fields) => fields.iter().flat_map(|f| f.1.iter().copied()).collect(),
            Sink::Tuple { values, .. } => values.clone(),
            Sink::Several(sinks) => sinks.iter().flat_map(Sink::roots).collect(),
        }
    }

    /// The `&mut` arrays the function writes, as (name, type).
    fn out_args(&self) -> Vec<(Ident, &TokenStream)> {
        match self {
            Sink::Entries { out, ty, .. } => vec![(id_tok(out), ty)],
            Sink::Several(sinks) => sinks.iter().flat_map(Sink::out_args).collect(),
            Sink::Outputs(_) | Sink::Tuple { .. } => Vec::new(),
        }
    }
}

/// One generated function.
struct Function {
    name: &'static str,
    doc: String,
    /// Takes `t` and the muscle phases (everything but the energy does).
    timed: bool,
    /// On a throw's hot path (f, ∂f/∂y, ∂f/∂t, the torques at each sample): also emitted as
    /// `NAME_inline`, `#[inline(always)]`, so that a kernel compiled for a wider
    /// instruction set (`lanes::Isa::run`) compiles the whole body for it.
    hot: bool,
    /// Its independent exps computed in one `Real::exp_many` call (one throw's f only:
    /// with ∂f/∂y and ∂f/∂t too, rustc 1.95's LLVM crashed compiling the runtime).
    batch_exps: bool,
    sink: Sink,
}

/// The fields of the generated `Outputs<R>` with their docs, in order.
const OUTPUT_FIELDS: [(&str, &str, bool); 7] = [
    (
        "joint_muscle_torque_nm",
        "Net muscle torque on each joint (N·m).",
        false,
    ),
    ("activation", "ACT (0..1).", true),
    (
        "sec_torque_nm",
        "SEC torque = CC torque (N·m, muscle's action frame).",
        true,
    ),
    ("pec_torque_nm", "PEC torque (N·m, action frame).", true),
    ("muscle_torque_nm", "SEC + PEC (N·m, action frame).", true),
    (
        "isometric_torque_nm",
        "Isometric capability MH (N·m).",
        true,
    ),
    (
        "cc_velocity_rad_s",
        "CC velocity (rad/s, shortening positive).",
        true,
    ),
];

/// The table of generated functions.
fn functions(sys: &SystemModel, names: &Names) -> Vec<Function> {
    let a = &sys.arena;
    let dim = sys.dim();
    let state = |i: usize| names.state[i].clone();
    let nonzero = |ids: &[Id]| -> Vec<(usize, Id)> {
        ids.iter()
            .enumerate()
            .filter(|(_, &id)| a.constant(id) != Some(0.0))
            .map(|(k, &id)| (k, id))
            .collect()
    };
    let jacobian_sink = || Sink::Entries {
        out: "jac",
        ty: quote!([R; DIM * DIM]),
        entries: nonzero(&sys.jacobian)
            .into_iter()
            .map(|(k, id)| (names.jacobian_entry(k % dim, k / dim), id))
            .collect(),
    };
    let time_derivative_sink = || Sink::Entries {
        out: "dfdt",
        ty: quote!([R; DIM]),
        entries: nonzero(&sys.time_derivative)
            .into_iter()
            .map(|(i, id)| (state(i), id))
            .collect(),
    };
    let muscle_field = |f: fn(&crate::muscle::MuscleExprs) -> Id| -> Vec<Id> {
        sys.muscles.iter().map(f).collect()
    };
    vec![
        Function {
            name: "rhs",
            doc: "dy = f(t, y): t in s, y = (θ rad, θ̇ rad/s, c rad), every entry written.".into(),
            timed: true,
            hot: true,
            batch_exps: false,
            sink: Sink::Entries {
                out: "dy",
                ty: quote!([R; DIM]),
                entries: sys.rhs.iter().enumerate().map(|(i, &id)| (state(i), id)).collect(),
            },
        },
        Function {
            name: "rhs_one_throw",
            doc: "[`Arm::rhs`] scheduled for one throw (`R = f64`): the same values, bit for bit,\n\
                  with the exps that depend on no other exp computed together\n\
                  (`Real::exp_many`: three 8-wide vector exps for the bundled arm's 24).\n\
                  Over lanes it is slower than `rhs` (measured: 18 % fewer throws/s), which\n\
                  keeps each exp in its branch."
                .into(),
            timed: true,
            hot: true,
            batch_exps: true,
            sink: Sink::Entries {
                out: "dy",
                ty: quote!([R; DIM]),
                entries: sys.rhs.iter().enumerate().map(|(i, &id)| (state(i), id)).collect(),
            },
        },
        Function {
            name: "jacobian",
            doc: "∂f/∂y, column-major (`jac[JAC_<row>_BY_<column>]`, `JAC_…` = row + column · DIM).\n\
                  Only the structural non-zeros are written: `jac` must arrive zeroed."
                .into(),
            timed: true,
            hot: true,
            batch_exps: false,
            sink: jacobian_sink(),
        },
        Function {
            name: "time_derivative",
            doc: "∂f/∂t. Only the non-zeros are written: `dfdt` must arrive zeroed.".into(),
            timed: true,
            hot: true,
            batch_exps: false,
            sink: time_derivative_sink(),
        },
        Function {
            name: "jacobian_and_time_derivative",
            doc: "[`Arm::jacobian`] and [`Arm::time_derivative`] at one (t, y), as a step's start\n\
                  needs them: one body, so what the two share (the muscles' exps, force\n\
                  curves and their partials) is computed once. The same values, bit for bit.\n\
                  Both arrays must arrive zeroed."
                .into(),
            timed: true,
            hot: true,
            batch_exps: false,
            sink: Sink::Several(vec![jacobian_sink(), time_derivative_sink()]),
        },
        Function {
            name: "muscle_torques",
            doc: "Each muscle's SEC + PEC torque (N·m, action frame): the `muscle_torque_nm` of\n\
                  [`Arm::outputs`], for less work (the limit checks read it at every sample)."
                .into(),
            timed: true,
            hot: true,
            batch_exps: false,
            sink: Sink::Entries {
                out: "torque_nm",
                ty: quote!([R; N_MUSCLES]),
                entries: sys
                    .muscles
                    .iter()
                    .enumerate()
                    .map(|(m, e)| (names.muscle[m].clone(), e.total_torque))
                    .collect(),
            },
        },
        Function {
            name: "outputs",
            doc: "Muscle quantities at (t, y), for the analyses (θ̈ is in `rhs`).".into(),
            timed: true,
            hot: false,
            batch_exps: false,
            sink: Sink::Outputs(vec![
                (OUTPUT_FIELDS[0].0, sys.joint_torque.clone()),
                (OUTPUT_FIELDS[1].0, muscle_field(|m| m.activation)),
                (OUTPUT_FIELDS[2].0, muscle_field(|m| m.sec_torque)),
                (OUTPUT_FIELDS[3].0, muscle_field(|m| m.pec_torque)),
                (OUTPUT_FIELDS[4].0, muscle_field(|m| m.total_torque)),
                (OUTPUT_FIELDS[5].0, muscle_field(|m| m.isometric_torque)),
                (OUTPUT_FIELDS[6].0, muscle_field(|m| m.cc_velocity)),
            ]),
        },
        Function {
            name: "energy",
            doc: "(kinetic, potential) energy of the chain (J); potential is zero at shoulder\nheight."
                .into(),
            timed: false,
            hot: false,
            batch_exps: false,
            sink: Sink::Tuple {
                ty: quote!((R, R)),
                values: vec![sys.kinetic, sys.potential],
            },
        },
    ]
}

/// Writes the code of one function body.
/// Where a node's value is used (see `Body::guards`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Guard {
    Always,
    /// Only where the per-lane condition (the first) is the second.
    When(Id, bool),
}

/// `Select(c, x, y)` that is written `max` or `min` (both operands computed).
fn is_min_max(a: &Arena, c: Id, x: Id, y: Id) -> bool {
    matches!(a.node(c), Node::Less(p, q) if (x, y) == (q, p) || (x, y) == (p, q))
}

/// The statements written so far and the names they took.
struct Emission {
    out: TokenStream,
    unnamed: usize,
    names_taken: BTreeSet<String>,
}

impl Emission {
    /// `base`, or `base_2`, `base_3`… if taken.
    fn fresh(&mut self, base: &str) -> String {
        let mut name = base.to_string();
        let mut k = 2;
        while !self.names_taken.insert(name.clone()) {
            name = format!("{base}_{k}");
            k += 1;
        }
        name
    }
}

struct Body<'a> {
    a: &'a Arena,
    params: &'a [String],
    names: &'a Names,
    /// Hoisted parameter-only nodes: `d.<field>`.
    hoisted: &'a HashMap<Id, String>,
    /// Whether parameter-only nodes are hoisted (false inside `Derived::new` itself).
    use_hoisted: bool,
    /// `dep[k]`: node k depends on state, time or phase, so it has type `R` (an
    /// `R::Bool` if boolean); otherwise it is an `f64` (a `bool`).
    dep: &'a [bool],
    bound: HashMap<Id, Ident>,
    /// Whether independent exps are computed together (`Body::exp_batch`).
    batch_exps: bool,
}

impl Body<'_> {
    fn leaf(&self, n: Node) -> TokenStream {
        match n {
            Node::Sym(Sym::Time) => quote!(t),
            Node::Sym(Sym::State(i)) => {
                let i = &self.names.state[i];
                quote!(y[#i])
            }
            Node::Sym(Sym::Param(i)) => {
                let f = id_tok(&self.params[i]);
                quote!(p.#f)
            }
            Node::Sym(Sym::Phase(m, f)) => {
                let m = &self.names.muscle[m];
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
                let m = &self.names.muscle[m];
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

    /// Whether `id` has type `R` (rather than `f64`).
    fn per_lane(&self, id: Id) -> bool {
        self.dep[id.0 as usize]
    }

    /// `id` as an `R`: per-lane values as they are, shared ones splatted.
    fn lane_operand(&self, id: Id, min: Prec) -> TokenStream {
        if self.per_lane(id) {
            return self.operand(id, min);
        }
        match self.a.constant(id) {
            Some(0.0) => quote!(R::ZERO),
            Some(1.0) => quote!(R::ONE),
            Some(c) => {
                let (v, _) = float(c);
                quote!(R::splat(#v))
            }
            None => {
                let (v, _) = self.expr(id);
                quote!(::lanes::Scalar::<R>::lift(#v))
            }
        }
    }

    /// Costs nothing to have at hand: a leaf, a constant, a bound or hoisted value.
    fn at_hand(&self, id: Id) -> bool {
        is_leaf(self.a.node(id)) || self.bound.contains_key(&id) || self.hoisted_here(id).is_some()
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

    /// The else-branch of an `if`: `else if …` when it is itself an inline `if`.
    fn else_branch(&self, id: Id, lanes: bool) -> TokenStream {
        let inline_if = !self.bound.contains_key(&id)
            && self.hoisted_here(id).is_none()
            && matches!(self.a.node(id), Node::Select(c, ..) if !self.per_lane(c));
        if inline_if {
            let (e, _) = self.expr(id);
            quote!(else #e)
        } else {
            let e = if lanes {
                self.lane_operand(id, Prec::Block)
            } else {
                self.shared_operand(id)
            };
            quote!(else { #e })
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
                    let v = self.shared_operand(x);
                    (quote!(::lanes::Real::powi(#v, #n)), Prec::Atom)
                }
            }
            Node::Sin(x) => self.function(x, "sin"),
            Node::Cos(x) => self.function(x, "cos"),
            Node::Exp(x) => self.function(x, "exp"),
            Node::Ln(x) => self.function(x, "ln"),
            Node::Sqrt(x) => {
                // IEEE-exact: std's `f64::sqrt` and `Real::sqrt` agree in every lane.
                let v = self.operand(x, Prec::Atom);
                (quote!(#v.sqrt()), Prec::Atom)
            }
            Node::Less(x, y) if self.per_lane(id) => {
                let l = self.lane_operand(x, Prec::Atom);
                let r = self.lane_operand(y, Prec::Block);
                (quote!(#l.lt(#r)), Prec::Atom)
            }
            Node::Less(x, y) => {
                let l = self.shared_operand(x);
                let r = self.shared_operand(y);
                (quote!(::lanes::Real::lt(#l, #r)), Prec::Atom)
            }
            // `if p < q { q } else { p }` is `q.max(p)` and `if p < q { p } else { q }` is
            // `p.min(q)`, exactly (NaN and signed zeros included: `Real::max` and
            // `Real::min` are these selects).
            Node::Select(c, x, y) if is_min_max(a, c, x, y) => {
                let Node::Less(p, q) = a.node(c) else {
                    unreachable!("matched above")
                };
                let (m, first, second) = if (x, y) == (q, p) {
                    (id_tok("max"), q, p)
                } else {
                    (id_tok("min"), p, q)
                };
                if self.per_lane(id) {
                    let l = self.lane_operand(first, Prec::Atom);
                    let r = self.lane_operand(second, Prec::Block);
                    (quote!(#l.#m(#r)), Prec::Atom)
                } else {
                    let l = self.shared_operand(first);
                    let r = self.shared_operand(second);
                    (quote!(::lanes::Real::#m(#l, #r)), Prec::Atom)
                }
            }
            // A condition that differs between lanes: lanes take both branches and
            // blend; one throw takes one. The value selected is computed the same way.
            Node::Select(c, x, y) if self.per_lane(c) => {
                let eager = self.at_hand(x) && self.at_hand(y);
                let (c, _) = self.expr(c);
                let x = self.lane_operand(x, Prec::Block);
                let y = self.lane_operand(y, Prec::Block);
                if eager {
                    (quote!(R::select(#c, #x, #y)), Prec::Atom)
                } else {
                    (quote!(::lanes::branch!(#c, #x, #y)), Prec::Atom)
                }
            }
            Node::Select(c, x, y) => {
                let lanes = self.per_lane(id);
                let (c, _) = self.expr(c);
                let x = if lanes {
                    self.lane_operand(x, Prec::Block)
                } else {
                    self.shared_operand(x)
                };
                let otherwise = self.else_branch(y, lanes);
                (quote!(if #c { #x } #otherwise), Prec::Block)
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
            let v = self.shared_operand(x);
            (quote!(::lanes::Real::#m(#v)), Prec::Atom)
        }
    }

    /// A parameter-only `id` where a value of the parameters' type `S` is needed (a
    /// function's argument, a branch's value): a constant is made an `S`.
    fn shared_operand(&self, id: Id) -> TokenStream {
        match self.a.constant(id) {
            Some(c) => {
                let (v, _) = float(c);
                quote!(<S as ::lanes::Real>::splat(#v))
            }
            None => self.expr(id).0,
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
        for n in [
            "t",
            "y",
            "p",
            "d",
            "ph",
            "dy",
            "jac",
            "dfdt",
            "torque_nm",
            "out",
            "R",
            "S",
        ] {
            names_taken.insert(n.to_string());
        }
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
        let batch = self.exp_batch(&order);
        let after_batch = self.after_batch(&order, &batch);
        let mut state = Emission {
            out: TokenStream::new(),
            unnamed: 0,
            names_taken,
        };
        for &id in order.iter().filter(|id| !after_batch.contains(id)) {
            self.bind(id, &uses, &pairs, &mut state);
        }
        if !batch.is_empty() {
            self.bind_exp_batch(&batch, &order, &after_batch, roots, &mut state);
        }
        for &id in order.iter().filter(|id| after_batch.contains(id)) {
            self.bind(id, &uses, &pairs, &mut state);
        }
        state.out
    }

    /// The `let` of `id` if it is shared or named (a `sin_cos` pair binds both).
    fn bind(
        &mut self,
        id: Id,
        uses: &HashMap<Id, usize>,
        pairs: &HashMap<Id, (Id, Id)>,
        st: &mut Emission,
    ) {
        let a = self.a;
        let n = a.node(id);
        if is_leaf(n) || self.hoisted_here(id).is_some() || self.bound.contains_key(&id) {
            return;
        }
        if let Some(&(sn, cs)) = pairs.get(&id) {
            let x = match a.node(sn) {
                Node::Sin(x) => x,
                _ => unreachable!("paired with a sine"),
            };
            let call = if self.per_lane(x) {
                let v = self.operand(x, Prec::Atom);
                quote!(#v.sin_cos())
            } else {
                let v = self.shared_operand(x);
                quote!(::lanes::Real::sin_cos(#v))
            };
            st.unnamed += 1;
            let (vs, vc) = (
                id_tok(&format!("s{}", st.unnamed)),
                id_tok(&format!("c{}", st.unnamed)),
            );
            st.out.extend(quote!(let (#vs, #vc) = #call;));
            self.bound.insert(sn, vs);
            self.bound.insert(cs, vc);
            return;
        }
        let shared = uses.get(&id).copied().unwrap_or(0) >= 2;
        let named = a.name_of(id).is_some();
        if !(shared || (named && !matches!(n, Node::Less(..)))) {
            return;
        }
        let base = match a.name_of(id) {
            Some(s) => ident(s),
            None => {
                st.unnamed += 1;
                format!("t{}", st.unnamed)
            }
        };
        let name = st.fresh(&base);
        let (e, _) = self.expr(id);
        let v = id_tok(&name);
        st.out.extend(quote!(let #v = #e;));
        self.bound.insert(id, v);
    }

    /// The exps to compute together: every per-lane `exp` whose argument involves no
    /// other exp (in the arm: each muscle's activation, SEC, isometric and PEC
    /// exponentials, all independent of one another). Empty if fewer than two.
    fn exp_batch(&self, order: &BTreeSet<Id>) -> Vec<Id> {
        let a = self.a;
        let candidate = |id: Id| {
            matches!(a.node(id), Node::Exp(_))
                && self.per_lane(id)
                && self.hoisted_here(id).is_none()
        };
        // Whether a node's value involves a candidate exp (ids ascend children first).
        let mut involves: HashMap<Id, bool> = HashMap::new();
        let mut batch = Vec::new();
        for &id in order {
            let below = self.hoisted_here(id).is_none()
                && a.children(id)
                    .into_iter()
                    .any(|c| involves.get(&c).copied().unwrap_or(false));
            if candidate(id) && !below {
                batch.push(id);
            }
            involves.insert(id, below || candidate(id));
        }
        if batch.len() < 2 || !self.batch_exps {
            batch.clear();
        }
        batch
    }

    /// The nodes of `order` whose value involves an exp of `batch`: bound after it.
    fn after_batch(&self, order: &BTreeSet<Id>, batch: &[Id]) -> BTreeSet<Id> {
        let mut after: BTreeSet<Id> = batch.iter().copied().collect();
        for &id in order {
            if self.hoisted_here(id).is_none()
                && self.a.children(id).into_iter().any(|c| after.contains(&c))
            {
                after.insert(id);
            }
        }
        after
    }

    /// `let [e1, …] = R::exp_many([x1, …], [wanted1, …]);` for the exps of `batch`.
    ///
    /// An exp used only in one arm of a per-lane branch is wanted where the branch's
    /// condition takes that arm, so that lanes skip it as they skip the arm
    /// (`lanes::branch!`); the condition must not itself involve the batch.
    fn bind_exp_batch(
        &mut self,
        batch: &[Id],
        order: &BTreeSet<Id>,
        after: &BTreeSet<Id>,
        roots: &[Id],
        st: &mut Emission,
    ) {
        let a = self.a;
        let guards = self.guards(order, roots);
        let mut args = Vec::new();
        let mut wanted = Vec::new();
        let mut names = Vec::new();
        for &id in batch {
            let Node::Exp(x) = a.node(id) else {
                unreachable!("the batch holds exps")
            };
            args.push(self.lane_operand(x, Prec::Block));
            wanted.push(match guards.get(&id) {
                Some(&Guard::When(c, arm)) if !after.contains(&c) && self.per_lane(c) => {
                    let (c, _) = self.expr(c);
                    if arm {
                        quote!(#c)
                    } else {
                        quote!(!#c)
                    }
                }
                _ => quote!(<R::Bool as ::lanes::Bool>::splat(true)),
            });
            st.unnamed += 1;
            let name = st.fresh(&format!("e{}", st.unnamed));
            names.push(id_tok(&name));
        }
        st.out.extend(quote! {
            let [#(#names),*] = <R as ::lanes::Real>::exp_many([#(#args),*], [#(#wanted),*]);
        });
        for (&id, name) in batch.iter().zip(names) {
            self.bound.insert(id, name);
        }
    }

    /// For each node below the function's roots, the branch arm it is used in: a node
    /// used only in the taken arm of `Select(c, ..)`'s per-lane condition `c` (or only
    /// below such uses) is `When(c, true)` (`false` for the other arm); one used in
    /// several places under different guards is `Always`. Conservative: of nested
    /// conditions only the innermost is kept.
    fn guards(&self, order: &BTreeSet<Id>, roots: &[Id]) -> HashMap<Id, Guard> {
        let a = self.a;
        let mut guard: HashMap<Id, Guard> = roots.iter().map(|&r| (r, Guard::Always)).collect();
        for &id in order.iter().rev() {
            if self.hoisted_here(id).is_some() {
                continue;
            }
            let g = guard.get(&id).copied().unwrap_or(Guard::Always);
            let mut give = |c: Id, h: Guard| {
                guard
                    .entry(c)
                    .and_modify(|e| {
                        if *e != h {
                            *e = Guard::Always;
                        }
                    })
                    .or_insert(h);
            };
            match a.node(id) {
                Node::Select(c, x, y) if self.per_lane(c) && !is_min_max(a, c, x, y) => {
                    give(c, g);
                    give(x, Guard::When(c, true));
                    give(y, Guard::When(c, false));
                }
                _ => {
                    for c in a.children(id) {
                        give(c, g);
                    }
                }
            }
        }
        guard
    }

    /// The statements of a function: bindings, then the writes or the returned value.
    fn function_body(&mut self, sink: &Sink) -> TokenStream {
        let lets = self.bindings(&sink.roots());
        let tail = self.tail(sink);
        quote!(#lets #tail)
    }

    /// The writes or the returned value, once every binding is made.
    fn tail(&self, sink: &Sink) -> TokenStream {
        let value = |b: &Self, id: Id| b.lane_operand(id, Prec::Block);
        match sink {
            Sink::Entries { out, entries, .. } => {
                let out = id_tok(out);
                let writes = entries.iter().map(|(at, id)| {
                    let e = value(self, *id);
                    quote!(#out[#at] = #e;)
                });
                quote!(#(#writes)*)
            }
            Sink::Outputs(fields) => {
                let fields = fields.iter().map(|(name, ids)| {
                    let name = id_tok(name);
                    let values = ids.iter().map(|&id| value(self, id));
                    quote!(#name: [#(#values),*],)
                });
                quote!(Outputs { #(#fields)* })
            }
            Sink::Tuple { values, .. } => {
                let values = values.iter().map(|&id| value(self, id));
                quote!((#(#values),*))
            }
            Sink::Several(sinks) => {
                let tails = sinks.iter().map(|s| self.tail(s));
                quote!(#(#tails)*)
            }
        }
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

/// Field names for the hoisted nodes: the DAG's own name where it has one, else `k<n>`.
fn hoisted_names(a: &Arena, hoist_ids: &[Id]) -> HashMap<Id, String> {
    let mut out = HashMap::new();
    let mut taken: BTreeSet<String> = BTreeSet::new();
    for (k, &id) in hoist_ids.iter().enumerate() {
        let base = a.name_of(id).map(ident).unwrap_or_else(|| format!("k{k}"));
        let mut name = base.clone();
        let mut j = 2;
        while !taken.insert(name.clone()) {
            name = format!("{base}_{j}");
            j += 1;
        }
        out.insert(id, name);
    }
    out
}

/// The whole generated module as tokens.
pub fn emit(sys: &SystemModel) -> TokenStream {
    let a = &sys.arena;
    let n = sys.n_joints;
    let nm = sys.n_muscles;
    let dim = sys.dim();
    let params: Vec<String> = sys.params.iter().map(|p| p.ident.clone()).collect();
    let dep = runtime_dependence(a);
    let names = Names::new(sys);
    let table = functions(sys, &names);

    let all_roots: Vec<Id> = table.iter().flat_map(|f| f.sink.roots()).collect();
    let hoist_ids = hoistable(a, &all_roots, &dep);
    let hoisted = hoisted_names(a, &hoist_ids);

    let body = |use_hoisted: bool| Body {
        a,
        params: &params,
        names: &names,
        hoisted: &hoisted,
        use_hoisted,
        dep: &dep,
        bound: HashMap::new(),
        batch_exps: false,
    };

    // Derived::new
    let mut b = body(false);
    let derived_lets = b.bindings(&hoist_ids);
    let derived_fields: Vec<Ident> = hoist_ids.iter().map(|id| id_tok(&hoisted[id])).collect();
    let derived_values: Vec<TokenStream> = hoist_ids.iter().map(|&id| b.expr(id).0).collect();

    let phase_type: TokenStream = PHASE_TYPE.parse().expect("a Rust path");
    let functions: Vec<TokenStream> = table
        .iter()
        .map(|f| {
            let mut b = body(true);
            b.batch_exps = f.batch_exps;
            let stmts = b.function_body(&f.sink);
            let name = id_tok(f.name);
            let docs = doc(&f.doc);
            let timed = if f.timed {
                quote!(t: R, y: &[R; DIM], ph: &Phases<R>,)
            } else {
                quote!(y: &[R; DIM],)
            };
            let outs = f.sink.out_args();
            let out_arg = outs.iter().map(|(out, ty)| quote!(#out: &mut #ty));
            let out_arg = quote!(#(#out_arg),*);
            let ret = match &f.sink {
                Sink::Outputs(_) => quote!(-> Outputs<R>),
                Sink::Tuple { ty, .. } => quote!(-> #ty),
                Sink::Entries { .. } | Sink::Several(_) => quote!(),
            };
            // The function with its body; a hot one (see `Function::hot`) is two
            // functions: `NAME`, an ordinary function for every caller, and
            // `NAME_inline`, its body always inlined, for the kernels that compile it at
            // their own instruction set (`lanes::Isa::run`). Always inlining `NAME`
            // itself would paste the whole body into every caller.
            let with_body = |docs: TokenStream, inline: TokenStream, name: &Ident| {
                quote! {
                    #docs
                    #inline
                    pub fn #name<R: Real>(&self, #timed #out_arg) #ret
                    where
                        f64: Scalar<R>,
                        S: Scalar<R>,
                        R: Over<S>,
                    {
                        let (p, d) = (&self.p, &self.d);
                        #stmts
                    }
                }
            };
            if !f.hot {
                return with_body(docs, quote!(#[inline]), &name);
            }
            let inline_name = id_tok(&format!("{}_inline", f.name));
            let args = if f.timed {
                quote!(t, y, ph,)
            } else {
                quote!(y,)
            };
            let out_name = outs.iter().map(|(out, _)| out);
            let out_name = quote!(#(#out_name),*);
            let inline_doc = doc(&format!(
                "[`Arm::{}`], always inlined: for a kernel that compiles it at its own\n\
                 instruction set (`lanes::Isa::run`).",
                f.name
            ));
            let always = with_body(inline_doc, quote!(#[inline(always)]), &inline_name);
            quote! {
                #docs
                #[inline]
                pub fn #name<R: Real>(&self, #timed #out_arg) #ret
                where
                    f64: Scalar<R>,
                    S: Scalar<R>,
                    R: Over<S>,
                {
                    self.#inline_name(#args #out_name)
                }

                #always
            }
        })
        .collect();

    // State, muscle and Jacobian-entry constants.
    let state_consts: Vec<TokenStream> = names
        .state
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let (what, whose) = if i < n {
                ("angle (rad)", sys.joint_names[i].as_str())
            } else if i < 2 * n {
                ("angular velocity (rad/s)", sys.joint_names[i - n].as_str())
            } else {
                (
                    "contractile-component angle (rad)",
                    sys.muscle_names[i - 2 * n].as_str(),
                )
            };
            let d = doc(&format!("State index: {whose} {what}."));
            let i = idx(i);
            quote!(#d pub const #c: usize = #i;)
        })
        .collect();
    let muscle_consts: Vec<TokenStream> = names
        .muscle
        .iter()
        .enumerate()
        .map(|(m, c)| {
            let d = doc(&format!("Muscle index of {}.", sys.muscle_names[m]));
            let m = idx(m);
            quote!(#d pub const #c: usize = #m;)
        })
        .collect();
    let jac_consts: Vec<TokenStream> = sys
        .jacobian
        .iter()
        .enumerate()
        .filter(|(_, &id)| a.constant(id) != Some(0.0))
        .map(|(k, _)| {
            let (i, j) = (k % dim, k / dim);
            let c = names.jacobian_entry(i, j);
            let (row, col) = (&names.state[i], &names.state[j]);
            quote!(pub const #c: usize = #row + #col * DIM;)
        })
        .collect();
    let jac_nonzeros = idx(jac_consts.len());

    // Params
    let p_fields: Vec<Ident> = params.iter().map(|s| id_tok(s)).collect();
    let p_names: Vec<&String> = params.iter().collect();
    let p_index: Vec<Literal> = (0..params.len()).map(idx).collect();
    let n_params = idx(params.len());
    let p_docs: Vec<TokenStream> = sys.params.iter().map(|p| doc(&p.doc)).collect();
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

    let output_fields: Vec<TokenStream> = OUTPUT_FIELDS
        .iter()
        .map(|(name, text, per_muscle)| {
            let name = id_tok(name);
            let d = doc(text);
            let len = if *per_muscle {
                quote!(N_MUSCLES)
            } else {
                quote!(N_JOINTS)
            };
            quote!(#d pub #name: [R; #len],)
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
    let docs = [
        doc("Number of joints (and segments)."),
        doc("Number of muscles."),
        doc("State size: joint angles, joint velocities, CC angles."),
        doc("Structurally non-zero entries of ∂f/∂y."),
        doc("The spec's name."),
        doc("What shaped this code; a spec with another structure needs a rebuild."),
        doc("Joint names, proximal to distal."),
        doc("Muscle names, in the spec's order."),
        doc("Joint index of each muscle."),
        doc("+1 agonist, −1 antagonist."),
        doc("Every number the equations read, in SI units, of type `S`: `f64`, or a `lanes::Dual` \
             that carries derivatives with respect to some of them. `Default` is the spec's values."),
        doc("The numbers of a validated model of this structure."),
        doc("Parameter-only subexpressions, computed once per parameter set."),
        doc("Per-muscle and per-joint quantities at one instant (one throw, or one per lane)."),
        doc("The generated equations of motion of the arm."),
    ];
    let [d_n, d_nm, d_dim, d_nnz, d_spec, d_structure, d_joints, d_muscles, d_mjoint, d_msign, d_params, d_from, d_derived, d_outputs, d_arm] =
        docs;

    let d_phases = doc(
        "The activation phase of every muscle in the current piece (one throw's, or one per lane).",
    );
    quote! {
        use ::lanes::{Over, Real, Scalar};

        #d_n
        pub const N_JOINTS: usize = #n_l;
        #d_nm
        pub const N_MUSCLES: usize = #nm_l;
        #d_dim
        pub const DIM: usize = #dim_l;
        #d_nnz
        pub const JACOBIAN_NONZEROS: usize = #jac_nonzeros;
        #d_spec
        pub const SPEC_NAME: &str = #spec_name;
        #d_structure
        pub const STRUCTURE: &str = #structure;
        #d_joints
        pub const JOINT_NAMES: [&str; N_JOINTS] = [#(#joint_names),*];
        #d_muscles
        pub const MUSCLE_NAMES: [&str; N_MUSCLES] = [#(#muscle_names),*];
        #d_mjoint
        pub const MUSCLE_JOINT: [usize; N_MUSCLES] = [#(#muscle_joint),*];
        #d_msign
        pub const MUSCLE_SIGN: [f64; N_MUSCLES] = [#(#muscle_sign),*];

        #d_phases
        pub type Phases<R> = [#phase_type<R>; N_MUSCLES];

        #(#state_consts)*
        #(#muscle_consts)*
        #(#jac_consts)*

        /// Number of fields of [`Params`].
        pub const N_PARAMS: usize = #n_params;
        /// The fields of [`Params`], in order (the index of [`Params::map`]).
        pub const PARAM_NAMES: [&str; N_PARAMS] = [#(#p_names),*];

        #d_params
        #[derive(Debug, Clone, PartialEq)]
        pub struct Params<S = f64> {
            #(#p_docs pub #p_fields: S,)*
        }

        impl<S: Copy> Params<S> {
            /// The fields in the order of [`PARAM_NAMES`].
            pub fn values(&self) -> [S; N_PARAMS] {
                [#(self.#p_fields),*]
            }

            /// Field `k` (in the order of [`PARAM_NAMES`]) becomes `f(k, value)`: e.g. the
            /// same numbers as dual numbers seeded along chosen directions.
            pub fn map<T>(&self, mut f: impl FnMut(usize, S) -> T) -> Params<T> {
                Params { #(#p_fields: f(#p_index, self.#p_fields),)* }
            }
        }

        impl Default for Params {
            fn default() -> Self {
                Params { #(#p_fields: #p_defaults,)* }
            }
        }

        impl Params {
            #d_from
            pub fn from_model(m: &::model_spec::Model) -> Self {
                Params { #(#p_fields: #p_sources,)* }
            }
        }

        #d_derived
        #[derive(Debug, Clone, PartialEq)]
        struct Derived<S = f64> {
            #(#derived_fields: S,)*
        }

        impl<S: Real<Bool = bool>> Derived<S>
        where
            f64: Scalar<S>,
        {
            #[allow(clippy::let_and_return, clippy::redundant_field_names, unused_variables)]
            fn new(p: &Params<S>) -> Self {
                #derived_lets
                Derived { #(#derived_fields: #derived_values,)* }
            }
        }

        #d_outputs
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct Outputs<R = f64> {
            #(#output_fields)*
        }

        #d_arm
        #[derive(Debug, Clone, PartialEq)]
        pub struct Arm<S = f64> {
            p: Params<S>,
            d: Derived<S>,
        }

        #[allow(
            clippy::neg_multiply,
            clippy::needless_late_init,
            clippy::let_and_return,
            clippy::excessive_precision,
            clippy::unnecessary_cast,
            clippy::approx_constant,
            clippy::redundant_closure,
            clippy::identity_op,
            clippy::erasing_op,
            unused_variables,
            unused_parens
        )]
        impl<S: Real<Bool = bool>> Arm<S>
        where
            f64: Scalar<S>,
        {
            /// The equations with these numbers.
            pub fn new(p: Params<S>) -> Self {
                let d = Derived::new(&p);
                Arm { p, d }
            }

            /// The numbers the equations read.
            pub fn params(&self) -> &Params<S> {
                &self.p
            }

            #(#functions)*
        }
    }
}
