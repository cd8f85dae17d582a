//! Activation schedules and the pieces they cut a throw into.
//!
//! Within one piece every muscle's regime (passive or active) and the coefficients of its
//! activation curve are fixed, so the right-hand side is smooth there. The integrator
//! steps exactly onto each piece boundary, so no stage ever sees another piece's regime.
//! See docs/model.md, "Schedule and pieces".

use lanes::{Real, Scalar};
use model_spec::{Activation, Model};

/// One muscle's state of activation within one piece: of one throw (`R = f64`), or of
/// `L` throws at once (`R = lanes::F64s<L>`, lane l holding throw l's phase), which is
/// what the generated equations read.
///
/// ACT(t) = `base + amp · exp(−(t − t0_s)/tau_s)` (dimensionless, in [0, 1]; `base` is
/// the activation's level while it rises, docs/model.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MusclePhase<R: Real = f64> {
    /// False: the CC follows the joint and the SEC carries no torque.
    pub active: R::Bool,
    pub base: R,
    pub amp: R,
    /// s.
    pub t0_s: R,
    /// s; always > 0 so that the formula is finite even when `amp` is 0.
    pub tau_s: R,
}

impl MusclePhase {
    pub const PASSIVE: MusclePhase = MusclePhase {
        active: false,
        base: 0.0,
        amp: 0.0,
        t0_s: 0.0,
        tau_s: 1.0,
    };

    /// Activation at time `t_s`.
    pub fn activation(&self, t_s: f64) -> f64 {
        // lanes::exp (as the generated code): the same bits on every CPU, unlike glibc's.
        self.base + self.amp * lanes::exp(-(t_s - self.t0_s) / self.tau_s)
    }
}

impl<R: Real> Default for MusclePhase<R> {
    /// Passive in every lane.
    fn default() -> Self {
        Self::from_fn(|_| &MusclePhase::PASSIVE)
    }
}

impl<R: Real> MusclePhase<R> {
    /// Activation at time `t_s`, over the number type (bitwise
    /// [`MusclePhase::activation`] for `f64`).
    pub fn activation_at(&self, t_s: R) -> R {
        self.base + self.amp * (-(t_s - self.t0_s) / self.tau_s).exp()
    }

    /// Lane l holds `phase(l)`.
    #[inline(always)]
    pub fn from_fn<'a>(phase: impl Fn(usize) -> &'a MusclePhase) -> Self {
        MusclePhase {
            active: lanes::Bool::from_fn(|l| phase(l).active),
            base: R::from_fn(|l| phase(l).base),
            amp: R::from_fn(|l| phase(l).amp),
            t0_s: R::from_fn(|l| phase(l).t0_s),
            tau_s: R::from_fn(|l| phase(l).tau_s),
        }
    }

    /// Puts `phase` into lane `lane`.
    pub fn set_lane(&mut self, lane: usize, phase: &MusclePhase) {
        let active = self.active;
        self.active = lanes::Bool::from_fn(|l| {
            if l == lane {
                phase.active
            } else {
                lanes::Bool::lane(active, l)
            }
        });
        self.base.set_lane(lane, phase.base);
        self.amp.set_lane(lane, phase.amp);
        self.t0_s.set_lane(lane, phase.t0_s);
        self.tau_s.set_lane(lane, phase.tau_s);
    }
}

/// A time interval over which the system is smooth: of one throw (`R = f64`), or with
/// the derivatives of its times and phases with respect to schedule times
/// (`R = lanes::Dual<P>`, see [`pieces_over`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Piece<R: Real = f64> {
    /// s.
    pub start_s: R,
    /// s.
    pub end_s: R,
    /// One per muscle, in the model's muscle order.
    pub muscles: Vec<MusclePhase<R>>,
    /// Per muscle: its CC angle goes back to its joint (zero SEC stretch) on entering
    /// the piece (an onset from rest, or the return to passive).
    pub reset_cc: Vec<bool>,
}

/// Per muscle, its activations (sorted, disjoint): what `--muscle NAME=ON[:OFF]` edits.
pub type Schedule = Vec<Vec<Activation>>;

/// One activation with its times over a number type: [`Activation`]'s, or dual numbers
/// seeded to differentiate with respect to them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedActivation<R> {
    /// s.
    pub on_s: R,
    /// s; `None`: on to the end.
    pub off_s: Option<R>,
    /// The level the activation rises toward (0..1).
    pub level: f64,
}

/// What happens to one muscle at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// On, rising toward this level.
    On(f64),
    Off,
    Passive,
}

/// Cut `[0, end_s]` into pieces for the given schedule (one list per muscle, sorted by
/// onset, disjoint; each activation rising toward its level). `rise_tau_s`, `decay_tau_s`: τa, τd; `passive_below`: the activation
/// below which a decaying muscle goes passive.
pub fn pieces(
    schedule: &[Vec<Activation>],
    end_s: f64,
    rise_tau_s: f64,
    decay_tau_s: f64,
    passive_below: f64,
) -> Vec<Piece> {
    let timed: Vec<Vec<TimedActivation<f64>>> = schedule
        .iter()
        .map(|acts| {
            acts.iter()
                .map(|a| TimedActivation {
                    on_s: a.on_s,
                    off_s: a.off_s,
                    level: a.level,
                })
                .collect()
        })
        .collect();
    pieces_over(&timed, end_s, rise_tau_s, decay_tau_s, passive_below)
}

/// [`pieces`] over a number type: with `R = lanes::Dual<P>` and the schedule's times
/// seeded, every piece boundary (an onset, an offset, a passive switch) and every phase
/// coefficient carries its derivatives with respect to those times; the values are
/// bitwise [`pieces`]'s. The decisions (the order of events, whether a muscle goes
/// passive before its next onset) are taken on the values; where two events coincide
/// the boundary takes the first one's derivatives (the throw is not differentiable
/// there).
pub fn pieces_over<R: Real>(
    schedule: &[Vec<TimedActivation<R>>],
    end_s: f64,
    rise_tau_s: f64,
    decay_tau_s: f64,
    passive_below: f64,
) -> Vec<Piece<R>>
where
    f64: Scalar<R>,
{
    let value = |x: R| x.lane(0);
    // Per muscle: its events in time order, with the phase that starts at each and
    // whether the CC angle resets there.
    let mut timeline: Vec<Vec<(R, MusclePhase<R>, bool)>> = Vec::with_capacity(schedule.len());
    for acts in schedule {
        let mut events: Vec<(R, Event)> = Vec::new();
        let mut phase = MusclePhase::<R>::default();
        let mut reset;
        let mut out = Vec::new();
        for act in acts {
            events.push((act.on_s, Event::On(act.level)));
            if let Some(off) = act.off_s {
                events.push((off, Event::Off));
            }
        }
        let mut i = 0;
        while i < events.len() {
            let (t, ev) = events[i];
            let active = lanes::Bool::lane(phase.active, 0);
            match ev {
                Event::On(level) => {
                    let a0 = if active {
                        phase.activation_at(t)
                    } else {
                        R::splat(0.0)
                    };
                    reset = !active;
                    // ACT = level − (level − a0)·exp(−(t − t_a)/τa): the thesis's rise for
                    // level 1, bit for bit.
                    phase = MusclePhase {
                        active: lanes::Bool::splat(true),
                        base: R::splat(level),
                        amp: -(level - a0),
                        t0_s: t,
                        tau_s: R::splat(rise_tau_s),
                    };
                }
                Event::Off => {
                    let a_d = phase.activation_at(t);
                    reset = false;
                    phase = MusclePhase {
                        active: lanes::Bool::splat(true),
                        base: R::splat(0.0),
                        amp: a_d,
                        t0_s: t,
                        tau_s: R::splat(decay_tau_s),
                    };
                    // The passive switch, in closed form, if it comes before the next onset.
                    let next_on = events[i + 1..]
                        .iter()
                        .find(|(_, e)| matches!(e, Event::On(_)))
                        .map_or(f64::INFINITY, |(t, _)| value(*t));
                    if value(a_d) > passive_below {
                        let t_p = t + (a_d / passive_below).ln() * decay_tau_s;
                        if value(t_p) < next_on {
                            events.insert(i + 1, (t_p, Event::Passive));
                        }
                    } else if value(t) < next_on {
                        events.insert(i + 1, (t, Event::Passive));
                    }
                }
                Event::Passive => {
                    reset = true;
                    phase = MusclePhase::default();
                }
            }
            out.push((t, phase, reset));
            i += 1;
        }
        timeline.push(out);
    }

    // Breakpoints: every event time inside (0, end), each once (the first event's, on
    // ties: a stable sort).
    let mut cuts: Vec<R> = timeline
        .iter()
        .flatten()
        .map(|(t, ..)| *t)
        .filter(|&t| value(t) > 0.0 && value(t) < end_s)
        .collect();
    cuts.sort_by(|a, b| value(*a).total_cmp(&value(*b)));
    cuts.dedup_by(|a, b| value(*a) == value(*b));
    let mut bounds = vec![R::splat(0.0)];
    bounds.extend(cuts);
    bounds.push(R::splat(end_s));

    bounds
        .windows(2)
        .map(|w| {
            let (start, end) = (w[0], w[1]);
            let (muscles, reset_cc) = timeline
                .iter()
                .map(|events| {
                    // The phase in force at `start`: the last event at or before it.
                    let mut current = (MusclePhase::default(), false);
                    let mut set_at = f64::NEG_INFINITY;
                    for &(t, p, reset) in events {
                        if value(t) <= value(start) {
                            current = (p, reset);
                            set_at = value(t);
                        }
                    }
                    // A reset applies only on entering the piece where the event happened
                    // (an onset at t = 0 counts as the first piece's).
                    (current.0, current.1 && set_at == value(start))
                })
                .unzip();
            Piece {
                start_s: start,
                end_s: end,
                muscles,
                reset_cc,
            }
        })
        .collect()
}

/// The pieces of a model's own default schedule.
pub fn model_pieces(model: &Model, schedule: &[Vec<Activation>]) -> Vec<Piece> {
    pieces(
        schedule,
        model.end_time_s,
        model.rise_time_constant_s,
        model.decay_time_constant_s,
        model.regularisation.passive_below_activation,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn act(on_s: f64, off_s: Option<f64>) -> Activation {
        Activation::full(on_s, off_s)
    }

    #[test]
    fn optimal_throw_pieces() {
        // SE on at 0.2; SF on 0–0.1.
        let sched = vec![vec![act(0.2, None)], vec![act(0.0, Some(0.1))]];
        let p = pieces(&sched, 0.6, 0.005, 0.03, 1e-6);
        let t_p = 0.1 + 0.03 * ((1.0 - (-0.1f64 / 0.005).exp()) / 1e-6).ln();
        let starts: Vec<f64> = p.iter().map(|p| p.start_s).collect();
        assert_eq!(starts, vec![0.0, 0.1, 0.2, t_p]);
        assert_eq!(p.last().unwrap().end_s, 0.6);
        // SE passive until 0.2, then rising from 0 with a reset.
        assert!(!p[1].muscles[0].active);
        assert!(p[2].muscles[0].active && p[2].reset_cc[0]);
        assert!((p[2].muscles[0].activation(0.2)).abs() < 1e-15);
        // SF: active from 0 (reset on the first piece), decaying after 0.1, passive at t_p.
        assert!(p[0].muscles[1].active && p[0].reset_cc[1]);
        let a_d = 1.0 - (-0.1f64 / 0.005).exp();
        assert!((p[1].muscles[1].activation(0.1) - a_d).abs() < 1e-15);
        assert!(!p[1].reset_cc[1]);
        assert!(!p[3].muscles[1].active && p[3].reset_cc[1]);
        assert!((p[2].muscles[1].activation(t_p) - 1e-6).abs() < 1e-15);
    }

    #[test]
    fn a_graded_activation_rises_toward_its_level() {
        let level = 0.4;
        let sched = vec![vec![Activation {
            on_s: 0.1,
            off_s: Some(0.3),
            level,
        }]];
        let p = pieces(&sched, 1.0, 0.005, 0.03, 1e-6);
        let on = p[1].muscles[0];
        assert_eq!((on.base, on.amp), (level, -level));
        assert_eq!(on.activation(0.1), 0.0);
        let t = 0.1 + 0.005;
        let want = level - level * (-1.0f64).exp();
        assert!((on.activation(t) - want).abs() < 1e-15);
        // Deactivation from what was reached, and the passive switch from there.
        let a_d = on.activation(0.3);
        assert!((a_d - level).abs() < 1e-15);
        let off = p[2].muscles[0];
        assert_eq!((off.base, off.amp), (0.0, a_d));
        let t_p = 0.3 + 0.03 * (a_d / 1e-6).ln();
        assert_eq!(p[3].start_s, t_p);
        // Level 1 is the thesis's rise, bit for bit.
        let full = pieces(&[vec![act(0.1, None)]], 0.6, 0.005, 0.03, 1e-6);
        assert_eq!(
            (full[1].muscles[0].base, full[1].muscles[0].amp),
            (1.0, -1.0)
        );
    }

    #[test]
    fn switched_on_again_rises_from_leftover() {
        // On 0–0.1, on again at 0.12 while still decaying.
        let sched = vec![vec![act(0.0, Some(0.1)), act(0.12, None)]];
        let p = pieces(&sched, 0.5, 0.005, 0.03, 1e-6);
        assert_eq!(p.len(), 3);
        let a_d = 1.0 - (-0.1f64 / 0.005).exp();
        let a0 = a_d * (-0.02f64 / 0.03).exp();
        let on = p[2].muscles[0];
        assert!(on.active && !p[2].reset_cc[0]);
        assert!((on.activation(0.12) - a0).abs() < 1e-15);
        assert!((on.activation(10.0) - 1.0).abs() < 1e-15);
    }
}
