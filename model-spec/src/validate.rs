//! The rules a spec must satisfy. Every broken rule is collected (not just the first),
//! each naming the field path, the offending value and the rule, so that a user fixes
//! the whole file in one pass.

use std::collections::BTreeMap;
use std::fmt;

use crate::model::{from_valid_spec, Model};
use crate::spec::{ArmSpec, Side};

/// One broken rule: `segments[1].mass_kg = -1.3: must be > 0`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Violation {
    /// Field path in the spec, e.g. `muscles[2].joint`.
    pub path: String,
    /// The value as written (numbers in Rust's shortest round-trip form).
    pub value: String,
    /// The rule it breaks.
    pub rule: String,
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.path, self.value, self.rule)
    }
}

#[derive(Default)]
struct Rules {
    found: Vec<Violation>,
}

impl Rules {
    fn fail(&mut self, path: impl Into<String>, value: impl fmt::Display, rule: impl Into<String>) {
        self.found.push(Violation {
            path: path.into(),
            value: value.to_string(),
            rule: rule.into(),
        });
    }

    /// Finite, and then `ok(x)`; non-finite numbers are reported once, as such.
    fn number(&mut self, path: &str, x: f64, ok: impl Fn(f64) -> bool, rule: &str) -> bool {
        if !x.is_finite() {
            self.fail(path, x, "must be a finite number");
            false
        } else if !ok(x) {
            self.fail(path, x, rule);
            false
        } else {
            true
        }
    }

    fn positive(&mut self, path: &str, x: f64) -> bool {
        self.number(path, x, |x| x > 0.0, "must be > 0")
    }

    fn non_negative(&mut self, path: &str, x: f64) -> bool {
        self.number(path, x, |x| x >= 0.0, "must be >= 0")
    }

    fn finite(&mut self, path: &str, x: f64) -> bool {
        self.number(path, x, |_| true, "")
    }

    fn unique_names<'a>(&mut self, what: &str, field: &str, names: impl Iterator<Item = &'a str>) {
        let mut first: BTreeMap<&str, usize> = BTreeMap::new();
        for (i, n) in names.enumerate() {
            if n.trim().is_empty() {
                self.fail(
                    format!("{what}[{i}].{field}"),
                    format!("{n:?}"),
                    "must not be empty",
                );
            } else if let Some(j) = first.get(n) {
                self.fail(
                    format!("{what}[{i}].{field}"),
                    format!("{n:?}"),
                    format!("duplicate name (also {what}[{j}].{field})"),
                );
            } else {
                first.insert(n, i);
            }
        }
    }
}

/// Check every rule and build the SI model, or return every violation found.
pub fn validate(spec: &ArmSpec) -> Result<Model, Vec<Violation>> {
    let mut r = Rules::default();

    r.non_negative("gravity_m_s2", spec.gravity_m_s2);
    r.finite("trunk_tilt_back_rad", spec.trunk_tilt_back_rad);
    if spec.segments.is_empty() {
        r.fail("segments", "[]", "a chain needs at least one segment");
    }
    r.unique_names(
        "segments",
        "name",
        spec.segments.iter().map(|s| s.name.as_str()),
    );
    r.unique_names(
        "segments",
        "joint.name",
        spec.segments.iter().map(|s| s.joint.name.as_str()),
    );
    for (i, s) in spec.segments.iter().enumerate() {
        let p = format!("segments[{i}]");
        r.positive(&format!("{p}.mass_kg"), s.mass_kg);
        let length_ok = r.positive(&format!("{p}.length_m"), s.length_m);
        r.positive(
            &format!("{p}.inertia_about_cm_kg_m2"),
            s.inertia_about_cm_kg_m2,
        );
        if r.finite(&format!("{p}.cm_from_proximal_m"), s.cm_from_proximal_m)
            && length_ok
            && !(0.0..=s.length_m).contains(&s.cm_from_proximal_m)
        {
            r.fail(
                format!("{p}.cm_from_proximal_m"),
                s.cm_from_proximal_m,
                format!("must lie on the segment, in [0, length_m = {}]", s.length_m),
            );
        }
        let j = &s.joint;
        let p = format!("{p}.joint");
        r.non_negative(
            &format!("{p}.viscosity_nm_s_per_rad"),
            j.viscosity_nm_s_per_rad,
        );
        r.finite(
            &format!("{p}.initial_velocity_rad_s"),
            j.initial_velocity_rad_s,
        );
        r.finite(&format!("{p}.muscle_zero_rad"), j.muscle_zero_rad);
        r.number(
            &format!("{p}.flexion_sign"),
            j.flexion_sign,
            |x| x == 1.0 || x == -1.0,
            "must be 1 or -1",
        );
        let lo = r.finite(&format!("{p}.min_angle_rad"), j.min_angle_rad);
        let hi = r.finite(&format!("{p}.max_angle_rad"), j.max_angle_rad);
        let init = r.finite(&format!("{p}.initial_angle_rad"), j.initial_angle_rad);
        if lo && hi && j.min_angle_rad >= j.max_angle_rad {
            r.fail(
                format!("{p}.min_angle_rad"),
                j.min_angle_rad,
                format!("must be < max_angle_rad = {}", j.max_angle_rad),
            );
        } else if lo
            && hi
            && init
            && !(j.min_angle_rad..=j.max_angle_rad).contains(&j.initial_angle_rad)
        {
            r.fail(
                format!("{p}.initial_angle_rad"),
                j.initial_angle_rad,
                format!(
                    "must lie within the joint limits [{}, {}]",
                    j.min_angle_rad, j.max_angle_rad
                ),
            );
        }
    }

    if r.non_negative("ball.mass_kg", spec.ball.mass_kg) {
        if let Some(last) = spec.segments.last() {
            if last.mass_kg.is_finite() && last.mass_kg > 0.0 && spec.ball.mass_kg > last.mass_kg {
                r.fail(
                    "ball.mass_kg",
                    spec.ball.mass_kg,
                    format!(
                        "must not exceed the distal segment's mass ({} kg), which includes it",
                        last.mass_kg
                    ),
                );
            }
        }
    }
    let d = spec.ball.distance_from_proximal_m;
    if r.finite("ball.distance_from_proximal_m", d) {
        if let Some(last) = spec.segments.last() {
            if last.length_m.is_finite()
                && last.length_m > 0.0
                && !(0.0..=last.length_m).contains(&d)
            {
                r.fail(
                    "ball.distance_from_proximal_m",
                    d,
                    format!(
                        "must lie on the distal segment, in [0, {} m]",
                        last.length_m
                    ),
                );
            }
        }
    }
    r.finite(
        "landing_plane_below_shoulder_m",
        spec.landing_plane_below_shoulder_m,
    );

    let c = &spec.muscle_constants;
    r.number(
        "muscle_constants.mver",
        c.mver,
        |x| (0.0..1.0).contains(&x),
        "must be in [0, 1)",
    );
    r.positive("muscle_constants.mvshl", c.mvshl);
    r.number(
        "muscle_constants.mvml",
        c.mvml,
        |x| x > 1.0,
        "must be > 1 (lengthening torque exceeds isometric)",
    );
    r.positive(
        "activation.rise_time_constant_s",
        spec.activation.rise_time_constant_s,
    );
    r.positive(
        "activation.decay_time_constant_s",
        spec.activation.decay_time_constant_s,
    );

    let g = &spec.regularisation;
    r.number(
        "regularisation.lengthening_pole_fraction",
        g.lengthening_pole_fraction,
        |x| x > 0.0 && x < 1.0,
        "must be in (0, 1)",
    );
    r.number(
        "regularisation.isometric_torque_floor_fraction",
        g.isometric_torque_floor_fraction,
        |x| x > 0.0 && x < 1.0,
        "must be in (0, 1)",
    );
    r.number(
        "regularisation.passive_below_activation",
        g.passive_below_activation,
        |x| x > 0.0 && x < 1.0,
        "must be in (0, 1)",
    );

    r.unique_names(
        "muscles",
        "name",
        spec.muscles.iter().map(|m| m.name.as_str()),
    );
    for (i, m) in spec.muscles.iter().enumerate() {
        let p = format!("muscles[{i}]");
        if !spec.segments.iter().any(|s| s.joint.name == m.joint) {
            let joints: Vec<&str> = spec
                .segments
                .iter()
                .map(|s| s.joint.name.as_str())
                .collect();
            r.fail(
                format!("{p}.joint"),
                format!("{:?}", m.joint),
                if joints.is_empty() {
                    "no such joint (there are no segments)".to_string()
                } else {
                    format!("no such joint (joints: {})", joints.join(", "))
                },
            );
        }
        for (field, x) in [
            ("sesh", m.sesh),
            ("sexm_deg", m.sexm_deg),
            ("mmax_nm", m.mmax_nm),
            ("pesh", m.pesh),
            ("pexm_deg", m.pexm_deg),
            ("mxsh_rad", m.mxsh_rad),
            ("mvsh", m.mvsh),
            ("mvvm_rad_s", m.mvvm_rad_s),
            ("torque_limit_nm", m.torque_limit_nm),
        ] {
            r.positive(&format!("{p}.{field}"), x);
        }
        r.non_negative(&format!("{p}.pesl_nm_per_rad"), m.pesl_nm_per_rad);
        r.finite(&format!("{p}.mxoo_deg"), m.mxoo_deg);
        r.finite(&format!("{p}.mxsl_per_rad"), m.mxsl_per_rad);
    }
    for s in &spec.segments {
        let on_joint = |side| {
            spec.muscles
                .iter()
                .any(|m| m.joint == s.joint.name && m.side == side)
        };
        let (ag, an) = (on_joint(Side::Agonist), on_joint(Side::Antagonist));
        if ag != an {
            let (has, lacks) = if ag {
                ("an agonist", "antagonist")
            } else {
                ("an antagonist", "agonist")
            };
            r.fail(
                "muscles",
                format!("joint {:?}", s.joint.name),
                format!("has {has} but no {lacks}: each driven joint needs a pair"),
            );
        }
    }

    let t = &spec.throw;
    let end_ok = r.positive("throw.end_time_s", t.end_time_s);
    if r.positive("throw.sample_interval_s", t.sample_interval_s)
        && end_ok
        && t.sample_interval_s > t.end_time_s
    {
        r.fail(
            "throw.sample_interval_s",
            t.sample_interval_s,
            format!("must not exceed throw.end_time_s = {}", t.end_time_s),
        );
    }
    for (i, e) in spec.schedule.iter().enumerate() {
        let p = format!("schedule[{i}]");
        if !spec.muscles.iter().any(|m| m.name == e.muscle) {
            r.fail(
                format!("{p}.muscle"),
                format!("{:?}", e.muscle),
                "no such muscle",
            );
        }
        let on_ok = r.non_negative(&format!("{p}.on_s"), e.on_s);
        if on_ok && end_ok && e.on_s >= t.end_time_s {
            r.fail(
                format!("{p}.on_s"),
                e.on_s,
                format!(
                    "must be before the end of the throw (throw.end_time_s = {})",
                    t.end_time_s
                ),
            );
        }
        if let Some(off) = e.off_s {
            if r.finite(&format!("{p}.off_s"), off) && on_ok && off <= e.on_s {
                r.fail(
                    format!("{p}.off_s"),
                    off,
                    format!("must be after its onset (on_s = {})", e.on_s),
                );
            }
        }
    }
    // Two activations of one muscle must not overlap: the second would restart a muscle
    // that is still on.
    for (i, a) in spec.schedule.iter().enumerate() {
        for (j, b) in spec.schedule.iter().enumerate().skip(i + 1) {
            if a.muscle != b.muscle {
                continue;
            }
            let (first, second, fi, si) = if a.on_s <= b.on_s {
                (a, b, i, j)
            } else {
                (b, a, j, i)
            };
            let first_ends = first.off_s.unwrap_or(f64::INFINITY);
            if second.on_s < first_ends {
                r.fail(
                    format!("schedule[{si}].on_s"),
                    second.on_s,
                    format!(
                        "overlaps schedule[{fi}] of the same muscle ({}), which is on until {}",
                        first.muscle,
                        first
                            .off_s
                            .map_or("the end".to_string(), |x| format!("{x} s"))
                    ),
                );
            }
        }
    }

    if r.found.is_empty() {
        Ok(from_valid_spec(spec))
    } else {
        Err(r.found)
    }
}
