//! Activation schedules and the pieces they cut a throw into.
//!
//! Within one piece every muscle's regime (passive or active) and the coefficients of its
//! activation curve are fixed, so the right-hand side is smooth there. The integrator
//! steps exactly onto each piece boundary, so no stage ever sees another piece's regime.
//! See docs/model.md, "Schedule and pieces".

use lanes::{F64s, Mask};
use model_spec::{Activation, Model};

/// One muscle's state of activation within one piece.
///
/// ACT(t) = `base + amp · exp(−(t − t0_s)/tau_s)` (dimensionless, in [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MusclePhase {
    /// False: the CC follows the joint and the SEC carries no torque.
    pub active: bool,
    pub base: f64,
    pub amp: f64,
    /// s.
    pub t0_s: f64,
    /// s; always > 0 so that the formula is finite even when `amp` is 0.
    pub tau_s: f64,
    /// Reset this muscle's CC angle to the joint (zero SEC stretch) on entering the piece.
    pub reset_cc: bool,
}

impl MusclePhase {
    pub const PASSIVE: MusclePhase = MusclePhase {
        active: false,
        base: 0.0,
        amp: 0.0,
        t0_s: 0.0,
        tau_s: 1.0,
        reset_cc: false,
    };

    /// Activation at time `t_s`.
    pub fn activation(&self, t_s: f64) -> f64 {
        self.base + self.amp * (-(t_s - self.t0_s) / self.tau_s).exp()
    }
}

/// The phases of one muscle in `L` throws at once, for the generated lane functions
/// (`Arm::rhs_lanes`): lane l holds the [`MusclePhase`] in force in throw l.
/// `reset_cc` is not here: it acts on entering a piece, one throw at a time.
#[derive(Debug, Clone, Copy)]
pub struct MusclePhaseLanes<const L: usize> {
    pub active: Mask<L>,
    pub base: F64s<L>,
    pub amp: F64s<L>,
    /// s.
    pub t0_s: F64s<L>,
    /// s; > 0 in every lane.
    pub tau_s: F64s<L>,
}

impl<const L: usize> Default for MusclePhaseLanes<L> {
    /// Passive in every lane.
    fn default() -> Self {
        Self::from_fn(|_| &MusclePhase::PASSIVE)
    }
}

impl<const L: usize> MusclePhaseLanes<L> {
    /// Lane l holds `phase(l)`.
    #[inline]
    pub fn from_fn<'a>(phase: impl Fn(usize) -> &'a MusclePhase) -> Self {
        MusclePhaseLanes {
            active: Mask::from_array(std::array::from_fn(|l| phase(l).active)),
            base: F64s(std::array::from_fn(|l| phase(l).base)),
            amp: F64s(std::array::from_fn(|l| phase(l).amp)),
            t0_s: F64s(std::array::from_fn(|l| phase(l).t0_s)),
            tau_s: F64s(std::array::from_fn(|l| phase(l).tau_s)),
        }
    }

    /// Puts `phase` into lane `lane`.
    pub fn set_lane(&mut self, lane: usize, phase: &MusclePhase) {
        let mut active = self.active.to_array();
        active[lane] = phase.active;
        self.active = Mask::from_array(active);
        self.base.0[lane] = phase.base;
        self.amp.0[lane] = phase.amp;
        self.t0_s.0[lane] = phase.t0_s;
        self.tau_s.0[lane] = phase.tau_s;
    }
}

/// A time interval over which the system is smooth.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// s.
    pub start_s: f64,
    /// s.
    pub end_s: f64,
    /// One per muscle, in the model's muscle order.
    pub muscles: Vec<MusclePhase>,
}

/// Per muscle, its activations (sorted, disjoint): what `--muscle NAME=ON[:OFF]` edits.
pub type Schedule = Vec<Vec<Activation>>;

/// What happens to one muscle at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    On,
    Off,
    Passive,
}

/// Cut `[0, end_s]` into pieces for the given schedule (one list per muscle, sorted by
/// onset, disjoint). `rise_tau_s`, `decay_tau_s`: τa, τd; `passive_below`: the activation
/// below which a decaying muscle goes passive.
pub fn pieces(
    schedule: &[Vec<Activation>],
    end_s: f64,
    rise_tau_s: f64,
    decay_tau_s: f64,
    passive_below: f64,
) -> Vec<Piece> {
    // Per muscle: its events in time order, with the phase that starts at each.
    let mut timeline: Vec<Vec<(f64, MusclePhase)>> = Vec::with_capacity(schedule.len());
    for acts in schedule {
        let mut events: Vec<(f64, Event)> = Vec::new();
        let mut phase = MusclePhase::PASSIVE;
        let mut out = Vec::new();
        for act in acts {
            events.push((act.on_s, Event::On));
            if let Some(off) = act.off_s {
                events.push((off, Event::Off));
            }
        }
        let mut i = 0;
        while i < events.len() {
            let (t, ev) = events[i];
            match ev {
                Event::On => {
                    let a0 = if phase.active {
                        phase.activation(t)
                    } else {
                        0.0
                    };
                    let was_passive = !phase.active;
                    phase = MusclePhase {
                        active: true,
                        base: 1.0,
                        amp: -(1.0 - a0),
                        t0_s: t,
                        tau_s: rise_tau_s,
                        reset_cc: was_passive,
                    };
                }
                Event::Off => {
                    let a_d = phase.activation(t);
                    phase = MusclePhase {
                        active: true,
                        base: 0.0,
                        amp: a_d,
                        t0_s: t,
                        tau_s: decay_tau_s,
                        reset_cc: false,
                    };
                    // The passive switch, in closed form, if it comes before the next onset.
                    let next_on = events[i + 1..]
                        .iter()
                        .find(|(_, e)| *e == Event::On)
                        .map_or(f64::INFINITY, |(t, _)| *t);
                    if a_d > passive_below {
                        let t_p = t + decay_tau_s * (a_d / passive_below).ln();
                        if t_p < next_on {
                            events.insert(i + 1, (t_p, Event::Passive));
                        }
                    } else if t < next_on {
                        events.insert(i + 1, (t, Event::Passive));
                    }
                }
                Event::Passive => {
                    phase = MusclePhase {
                        reset_cc: true,
                        ..MusclePhase::PASSIVE
                    };
                }
            }
            out.push((t, phase));
            i += 1;
        }
        timeline.push(out);
    }

    // Breakpoints: every event time inside (0, end).
    let mut cuts: Vec<f64> = timeline
        .iter()
        .flatten()
        .map(|(t, _)| *t)
        .filter(|&t| t > 0.0 && t < end_s)
        .collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut bounds = vec![0.0];
    bounds.extend(cuts);
    bounds.push(end_s);

    bounds
        .windows(2)
        .map(|w| {
            let (start, end) = (w[0], w[1]);
            let muscles = timeline
                .iter()
                .map(|events| {
                    // The phase in force at `start`: the last event at or before it.
                    let mut current = MusclePhase::PASSIVE;
                    let mut set_at = f64::NEG_INFINITY;
                    for &(t, p) in events {
                        if t <= start {
                            current = p;
                            set_at = t;
                        }
                    }
                    // A reset applies only on entering the piece where the event happened
                    // (an onset at t = 0 counts as the first piece's).
                    current.reset_cc = current.reset_cc && set_at == start;
                    current
                })
                .collect();
            Piece {
                start_s: start,
                end_s: end,
                muscles,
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
        Activation { on_s, off_s }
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
        assert!(p[2].muscles[0].active && p[2].muscles[0].reset_cc);
        assert!((p[2].muscles[0].activation(0.2)).abs() < 1e-15);
        // SF: active from 0 (reset on the first piece), decaying after 0.1, passive at t_p.
        assert!(p[0].muscles[1].active && p[0].muscles[1].reset_cc);
        let a_d = 1.0 - (-0.1f64 / 0.005).exp();
        assert!((p[1].muscles[1].activation(0.1) - a_d).abs() < 1e-15);
        assert!(!p[1].muscles[1].reset_cc);
        assert!(!p[3].muscles[1].active && p[3].muscles[1].reset_cc);
        assert!((p[2].muscles[1].activation(t_p) - 1e-6).abs() < 1e-15);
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
        assert!(on.active && !on.reset_cc);
        assert!((on.activation(0.12) - a0).abs() < 1e-15);
        assert!((on.activation(10.0) - 1.0).abs() < 1e-15);
    }
}
