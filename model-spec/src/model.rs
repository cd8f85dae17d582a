//! The validated model in SI units with names resolved to indices: what the code
//! generator and the runtime consume. Built only by [`crate::validate()`], so every `Model`
//! satisfies the spec's rules.

use crate::spec::{
    ArmSpec, Conventions, LimitsJudged, MuscleConstants, Regularisation, SecActivationFactor, Side,
};

#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub name: String,
    /// m/s², acting along −y.
    pub gravity_m_s2: f64,
    pub segments: Vec<Segment>,
    pub muscles: Vec<Muscle>,
    pub ball: Ball,
    /// m below the shoulder.
    pub landing_plane_below_shoulder_m: f64,
    /// Index of the joint that is the shoulder for the landing plane and the release
    /// position (its position at t = 0 is their origin); 0, the chain's origin, unless
    /// the spec names another.
    pub shoulder_joint: usize,
    pub constants: MuscleConstants,
    /// τa (s).
    pub rise_time_constant_s: f64,
    /// τd (s).
    pub decay_time_constant_s: f64,
    pub conventions: Conventions,
    pub regularisation: Regularisation,
    /// Per muscle (same order as `muscles`): its activations, sorted by onset, disjoint.
    pub schedule: Vec<Vec<Activation>>,
    /// s.
    pub sample_interval_s: f64,
    /// s.
    pub end_time_s: f64,
    /// Which samples Table M3's limits judge a throw on.
    pub limits_judged: LimitsJudged,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub name: String,
    pub mass_kg: f64,
    pub length_m: f64,
    pub cm_from_proximal_m: f64,
    pub inertia_about_cm_kg_m2: f64,
    pub joint: Joint,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub viscosity_nm_s_per_rad: f64,
    pub initial_angle_rad: f64,
    pub initial_velocity_rad_s: f64,
    pub min_angle_rad: f64,
    pub max_angle_rad: f64,
    /// The muscles' angle zero in joint coordinates (rad): for the first joint the
    /// trunk tilt is already applied.
    pub muscle_zero_rad: f64,
    /// ±1, see [`crate::spec::JointSpec::flexion_sign`].
    pub flexion_sign: f64,
    /// Held at its initial angle (docs/model.md, "Locked joints").
    pub locked: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Ball {
    pub mass_kg: f64,
    pub distance_from_proximal_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Muscle {
    pub name: String,
    /// Index of the muscle's own joint (and of the segment distal to it): the first it
    /// crosses, `crossings[0].joint`.
    pub joint: usize,
    /// Every joint the muscle crosses, with its moment-arm ratio; the first is `joint`.
    /// One crossing has ratio 1.
    pub crossings: Vec<Crossing>,
    pub side: Side,
    pub sesh: f64,
    pub sexm_rad: f64,
    pub mmax_nm: f64,
    pub pesh: f64,
    pub pesl_nm_per_rad: f64,
    pub pexm_rad: f64,
    pub mxoo_rad: f64,
    pub mxsh_rad: f64,
    pub mxsl_per_rad: f64,
    pub mvsh: f64,
    pub mvvm_rad_s: f64,
    pub torque_limit_nm: f64,
}

/// One joint a muscle crosses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Joint index.
    pub joint: usize,
    /// Moment-arm ratio (docs/model.md).
    pub ratio: f64,
}

impl Muscle {
    /// +1 for an agonist, −1 for an antagonist: the sign of its torque on its own joint.
    pub fn action_sign(&self) -> f64 {
        match self.side {
            Side::Agonist => 1.0,
            Side::Antagonist => -1.0,
        }
    }

    /// The muscle's angle Σ ratio·θ_joint from the joint angles `theta` (rad), or its
    /// angular velocity from the joint velocities. For a muscle crossing one joint this
    /// is exactly that joint's value (its ratio is 1).
    ///
    /// Generic over the number type so that a state carrying derivatives (dual numbers)
    /// gets the same operations, and for `f64` the same bits.
    pub fn angle<T>(&self, theta: &[T]) -> T
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>,
    {
        let (first, rest) = self
            .crossings
            .split_first()
            .expect("a muscle crosses a joint");
        rest.iter()
            .fold(theta[first.joint] * first.ratio, |acc, c| {
                acc + theta[c.joint] * c.ratio
            })
    }

    /// Crosses more than one joint (its ratios are run-time parameters).
    pub fn is_multi_joint(&self) -> bool {
        self.crossings.len() > 1
    }
}

/// One on-interval of a muscle (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Activation {
    pub on_s: f64,
    /// `None`: stays on to the end of the throw.
    pub off_s: Option<f64>,
    /// The activation it rises toward, in (0, 1]; 1 unless the spec says otherwise.
    pub level: f64,
}

impl Activation {
    /// Full activation (level 1) from `on_s`, off at `off_s` if given.
    pub fn full(on_s: f64, off_s: Option<f64>) -> Activation {
        Activation {
            on_s,
            off_s,
            level: 1.0,
        }
    }
}

/// What shapes the generated code. Two models with the same structure share one build;
/// everything else is a runtime number.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Structure {
    pub segments: Vec<String>,
    /// (name, the indices of the joints crossed (its own first), side)
    pub muscles: Vec<(String, Vec<usize>, Side)>,
    /// Per joint: locked.
    pub locked: Vec<bool>,
    pub conventions: Conventions,
    pub clamp_negative_sec_in_shortening: bool,
}

impl Model {
    pub fn n_segments(&self) -> usize {
        self.segments.len()
    }

    pub fn n_muscles(&self) -> usize {
        self.muscles.len()
    }

    /// Joint angles, joint velocities, one CC angle per muscle.
    pub fn state_dim(&self) -> usize {
        2 * self.n_segments() + self.n_muscles()
    }

    pub fn muscle_index(&self, name: &str) -> Option<usize> {
        self.muscles.iter().position(|m| m.name == name)
    }

    pub fn structure(&self) -> Structure {
        Structure {
            segments: self.segments.iter().map(|s| s.name.clone()).collect(),
            muscles: self
                .muscles
                .iter()
                .map(|m| {
                    let joints = m.crossings.iter().map(|c| c.joint).collect();
                    (m.name.clone(), joints, m.side)
                })
                .collect(),
            locked: self.segments.iter().map(|s| s.joint.locked).collect(),
            conventions: self.conventions.clone(),
            clamp_negative_sec_in_shortening: self.regularisation.clamp_negative_sec_in_shortening,
        }
    }
}

impl Structure {
    /// A one-line fingerprint compiled into the generated code, so a run-time spec of
    /// another structure is refused with a clear message instead of mis-indexed.
    /// A muscle reads `name@segment:side`, with `+segment` for each further joint it
    /// crosses (named by the segment distal to it); locked joints are listed at the end
    /// only when there are any, so the thesis arm's fingerprint is what it always was.
    pub fn fingerprint(&self) -> String {
        let muscles: Vec<String> = self
            .muscles
            .iter()
            .map(|(n, joints, s)| {
                let crossed: Vec<&str> =
                    joints.iter().map(|&j| self.segments[j].as_str()).collect();
                format!("{n}@{}:{}", crossed.join("+"), side_word(*s))
            })
            .collect();
        let c = &self.conventions;
        let locked: Vec<&str> = self
            .segments
            .iter()
            .zip(&self.locked)
            .filter(|(_, &l)| l)
            .map(|(s, _)| s.as_str())
            .collect();
        let locked = if locked.is_empty() {
            String::new()
        } else {
            format!(" locked=[{}]", locked.join(","))
        };
        format!(
            "segments=[{}] muscles=[{}] torque_angle={:?} sec_stretch={:?} pec={:?} sec_factor={} clamp_sec={}{locked}",
            self.segments.join(","),
            muscles.join(","),
            c.torque_angle_frame,
            c.sec_stretch_frame,
            c.pec_stretch,
            factor_word(c.sec_activation_factor),
            self.clamp_negative_sec_in_shortening
        )
    }
}

fn side_word(s: Side) -> &'static str {
    match s {
        Side::Agonist => "agonist",
        Side::Antagonist => "antagonist",
    }
}

fn factor_word(f: SecActivationFactor) -> &'static str {
    match f {
        SecActivationFactor::Product => "product",
        SecActivationFactor::Sum => "sum",
        SecActivationFactor::Constant => "constant",
    }
}

/// Degrees to radians, for Table M2's angles.
pub(crate) fn rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// Build the SI model from a spec that passed every rule.
pub(crate) fn from_valid_spec(spec: &ArmSpec) -> Model {
    let joint_index = |name: &str| {
        spec.segments
            .iter()
            .position(|s| s.joint.name == name)
            .expect("validated: muscle joints exist")
    };
    let segments = spec
        .segments
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let j = &s.joint;
            // The first joint is measured from the vertical, its muscles from the trunk.
            let zero = if i == 0 {
                j.muscle_zero_rad - spec.trunk_tilt_back_rad
            } else {
                j.muscle_zero_rad
            };
            Segment {
                name: s.name.clone(),
                mass_kg: s.mass_kg,
                length_m: s.length_m,
                cm_from_proximal_m: s.cm_from_proximal_m,
                inertia_about_cm_kg_m2: s.inertia_about_cm_kg_m2,
                joint: Joint {
                    name: j.name.clone(),
                    viscosity_nm_s_per_rad: j.viscosity_nm_s_per_rad,
                    initial_angle_rad: j.initial_angle_rad,
                    initial_velocity_rad_s: j.initial_velocity_rad_s,
                    min_angle_rad: j.min_angle_rad,
                    max_angle_rad: j.max_angle_rad,
                    muscle_zero_rad: zero,
                    flexion_sign: j.flexion_sign,
                    locked: j.locked,
                },
            }
        })
        .collect();
    let muscles: Vec<Muscle> = spec
        .muscles
        .iter()
        .map(|m| {
            let crossings: Vec<Crossing> = match (&m.joint, &m.joints) {
                (Some(j), _) => vec![Crossing {
                    joint: joint_index(j),
                    ratio: 1.0,
                }],
                (None, Some(list)) => list
                    .iter()
                    .map(|c| Crossing {
                        joint: joint_index(&c.joint),
                        ratio: c.ratio,
                    })
                    .collect(),
                (None, None) => unreachable!("validated: a muscle names its joints"),
            };
            (m, crossings)
        })
        .map(|(m, crossings)| Muscle {
            name: m.name.clone(),
            joint: crossings[0].joint,
            crossings,
            side: m.side,
            sesh: m.sesh,
            sexm_rad: rad(m.sexm_deg),
            mmax_nm: m.mmax_nm,
            pesh: m.pesh,
            pesl_nm_per_rad: m.pesl_nm_per_rad,
            pexm_rad: rad(m.pexm_deg),
            mxoo_rad: rad(m.mxoo_deg),
            mxsh_rad: m.mxsh_rad,
            mxsl_per_rad: m.mxsl_per_rad,
            mvsh: m.mvsh,
            mvvm_rad_s: m.mvvm_rad_s,
            torque_limit_nm: m.torque_limit_nm,
        })
        .collect();
    let mut schedule = vec![Vec::new(); muscles.len()];
    for e in &spec.schedule {
        let i = muscles
            .iter()
            .position(|m| m.name == e.muscle)
            .expect("validated: schedule names muscles");
        schedule[i].push(Activation {
            on_s: e.on_s,
            off_s: e.off_s,
            level: e.level.unwrap_or(1.0),
        });
    }
    for s in &mut schedule {
        s.sort_by(|a: &Activation, b: &Activation| a.on_s.total_cmp(&b.on_s));
    }
    Model {
        name: spec.name.clone(),
        gravity_m_s2: spec.gravity_m_s2,
        segments,
        muscles,
        ball: Ball {
            mass_kg: spec.ball.mass_kg,
            distance_from_proximal_m: spec.ball.distance_from_proximal_m,
        },
        landing_plane_below_shoulder_m: spec.landing_plane_below_shoulder_m,
        shoulder_joint: spec.shoulder_joint.as_deref().map_or(0, joint_index),
        constants: spec.muscle_constants.clone(),
        rise_time_constant_s: spec.activation.rise_time_constant_s,
        decay_time_constant_s: spec.activation.decay_time_constant_s,
        conventions: spec.conventions.clone(),
        regularisation: spec.regularisation.clone(),
        schedule,
        sample_interval_s: spec.throw.sample_interval_s,
        end_time_s: spec.throw.end_time_s,
        limits_judged: spec.throw.limits_judged,
    }
}
