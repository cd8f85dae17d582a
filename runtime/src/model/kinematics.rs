//! Where the chain's points are and how they move, from its state: the geometry of
//! docs/model.md for any number of segments. x forward, y up (m); absolute angles φ from
//! the vertical, positive toward +x.

use lanes::{F64s, Real, Scalar};
use model_spec::Model;

/// A 2-vector (m, m/s or m/s²).
pub type Vec2 = [f64; 2];

/// Geometry and inertia of a chain, read once from a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Per segment (m).
    pub length_m: Vec<f64>,
    /// Per segment, CM from the proximal joint (m).
    pub cm_m: Vec<f64>,
    /// kg.
    pub mass_kg: Vec<f64>,
    /// kg·m², about the CM.
    pub inertia_kg_m2: Vec<f64>,
    /// Ball point on the distal segment, from its proximal joint (m).
    pub ball_m: f64,
    /// m/s².
    pub gravity_m_s2: f64,
}

impl Chain {
    pub fn from_model(m: &Model) -> Chain {
        Chain {
            length_m: m.segments.iter().map(|s| s.length_m).collect(),
            cm_m: m.segments.iter().map(|s| s.cm_from_proximal_m).collect(),
            mass_kg: m.segments.iter().map(|s| s.mass_kg).collect(),
            inertia_kg_m2: m
                .segments
                .iter()
                .map(|s| s.inertia_about_cm_kg_m2)
                .collect(),
            ball_m: m.ball.distance_from_proximal_m,
            gravity_m_s2: m.gravity_m_s2,
        }
    }

    pub fn n(&self) -> usize {
        self.length_m.len()
    }

    /// Absolute segment angles (rad) and angular velocities (rad/s) from joint ones.
    pub fn absolute(&self, y: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.n();
        let mut phi = Vec::with_capacity(n);
        let mut phi_dot = Vec::with_capacity(n);
        let (mut a, mut w) = (0.0, 0.0);
        for j in 0..n {
            a += y[j];
            w += y[n + j];
            phi.push(a);
            phi_dot.push(w);
        }
        (phi, phi_dot)
    }

    /// Position and velocity of the point `r` (m) along segment `seg` from its proximal
    /// joint.
    pub fn point(&self, y: &[f64], seg: usize, r: f64) -> (Vec2, Vec2) {
        let n = self.n();
        let (mut p, mut v) = ([0.0; 2], [0.0; 2]);
        let (mut phi, mut w) = (0.0, 0.0);
        for i in 0..=seg {
            phi += y[i];
            w += y[n + i];
            let l = if i == seg { r } else { self.length_m[i] };
            // The lanes crate's sin_cos, as `ball_lanes` uses: the release found from
            // many samples at once is the one found one sample at a time.
            let (s, c) = lanes::sin_cos(phi);
            p[0] += l * s;
            p[1] += l * c;
            v[0] += l * w * c;
            v[1] -= l * w * s;
        }
        (p, v)
    }

    /// [`Chain::ball`] at `L` states at once (SIMD lanes), bit for bit: `y(k)` is state
    /// component k in every lane. Returns (position, velocity) per lane.
    #[inline(always)]
    pub fn ball_lanes<const L: usize>(
        &self,
        y: impl Fn(usize) -> F64s<L>,
    ) -> ([F64s<L>; 2], [F64s<L>; 2]) {
        self.ball_over(y)
    }

    /// [`Chain::ball_lanes`] over any number type: `f64`, lanes, or dual numbers carrying
    /// the state's derivatives (a throw's gradient). Always inlined, so that a kernel
    /// ([`lanes::Isa::run`]) compiles it at its instruction set.
    #[inline(always)]
    pub fn ball_over<R: Real>(&self, y: impl Fn(usize) -> R) -> ([R; 2], [R; 2])
    where
        f64: Scalar<R>,
    {
        let n = self.n();
        let zero = R::splat(0.0);
        let (mut p, mut v) = ([zero; 2], [zero; 2]);
        let (mut phi, mut w) = (zero, zero);
        for i in 0..n {
            phi += y(i);
            w += y(n + i);
            let l = if i == n - 1 {
                self.ball_m
            } else {
                self.length_m[i]
            };
            let (s, c) = phi.sin_cos();
            p[0] += l * s;
            p[1] += l * c;
            v[0] += l * w * c;
            v[1] -= l * w * s;
        }
        (p, v)
    }

    /// Acceleration of the same point, given the joint accelerations θ̈ (rad/s²).
    pub fn point_acceleration(&self, y: &[f64], theta_ddot: &[f64], seg: usize, r: f64) -> Vec2 {
        let n = self.n();
        let mut a = [0.0; 2];
        let (mut phi, mut w, mut al) = (0.0, 0.0, 0.0);
        for i in 0..=seg {
            phi += y[i];
            w += y[n + i];
            al += theta_ddot[i];
            let l = if i == seg { r } else { self.length_m[i] };
            let (s, c) = lanes::sin_cos(phi);
            // d/dt of l·φ̇·(cos φ, −sin φ)
            a[0] += l * (al * c - w * w * s);
            a[1] += l * (-al * s - w * w * c);
        }
        a
    }

    /// The ball's position and velocity.
    pub fn ball(&self, y: &[f64]) -> (Vec2, Vec2) {
        self.point(y, self.n() - 1, self.ball_m)
    }
}

/// Horizontal distance (m) a drag-free ball released at `pos` with `vel` travels before
/// it falls through the plane `plane_below_m` below the origin (the shoulder).
///
/// Negative for a ball thrown backward; −∞ when it never reaches the plane (released
/// below it and not rising enough, or with no gravity and not descending).
pub fn projectile_range(pos: Vec2, vel: Vec2, gravity_m_s2: f64, plane_below_m: f64) -> f64 {
    let height = pos[1] + plane_below_m;
    let (vx, vy) = (vel[0], vel[1]);
    let flight_s = if gravity_m_s2 > 0.0 {
        let disc = vy * vy + 2.0 * gravity_m_s2 * height;
        if disc < 0.0 {
            return f64::NEG_INFINITY;
        }
        // The later root of height + vy·T − g·T²/2 = 0.
        (vy + disc.sqrt()) / gravity_m_s2
    } else if vy < 0.0 && height >= 0.0 {
        -height / vy
    } else {
        return f64::NEG_INFINITY;
    };
    if flight_s < 0.0 {
        return f64::NEG_INFINITY;
    }
    vx * flight_s
}

/// The partial derivatives of [`projectile_range`] with respect to the release position
/// and velocity, `(∂r/∂pos, ∂r/∂vel)` (m/m, m/(m/s)), where the range is finite and
/// smooth. With `H = pos_y + plane`, `D = vy² + 2gH`, flight time `T = (vy + √D)/g` and
/// range `vx T`: `∂r/∂vx = T`, `∂r/∂vy = vx (1 + vy/√D)/g`, `∂r/∂pos_y = vx/√D`; without
/// gravity `T = −H/vy`.
pub fn projectile_range_gradient(
    pos: Vec2,
    vel: Vec2,
    gravity_m_s2: f64,
    plane_below_m: f64,
) -> (Vec2, Vec2) {
    let height = pos[1] + plane_below_m;
    let (vx, vy) = (vel[0], vel[1]);
    if gravity_m_s2 > 0.0 {
        let root = (vy * vy + 2.0 * gravity_m_s2 * height).sqrt();
        let flight_s = (vy + root) / gravity_m_s2;
        (
            [0.0, vx / root],
            [flight_s, vx * (1.0 + vy / root) / gravity_m_s2],
        )
    } else {
        let flight_s = -height / vy;
        ([0.0, -vx / vy], [flight_s, vx * height / (vy * vy)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_range_gradient_is_the_derivative_of_the_range() {
        for (pos, vel, g) in [
            ([0.3, 0.4], [12.0, 5.0], 9.81),
            ([-0.2, -0.6], [20.0, -3.0], 9.81),
            ([0.1, 0.5], [8.0, -2.0], 0.0),
        ] {
            let (dp, dv) = projectile_range_gradient(pos, vel, g, 2.0);
            let r = |p: Vec2, v: Vec2| projectile_range(p, v, g, 2.0);
            let h = 1e-6;
            let cd = |f: &dyn Fn(f64) -> f64| (f(h) - f(-h)) / (2.0 * h);
            let want = [
                cd(&|e| r([pos[0] + e, pos[1]], vel)),
                cd(&|e| r([pos[0], pos[1] + e], vel)),
                cd(&|e| r(pos, [vel[0] + e, vel[1]])),
                cd(&|e| r(pos, [vel[0], vel[1] + e])),
            ];
            let got = [dp[0], dp[1], dv[0], dv[1]];
            for (g_, w) in got.iter().zip(want) {
                assert!(
                    (g_ - w).abs() < 1e-7 * (1.0 + w.abs()),
                    "{got:?} against {want:?}"
                );
            }
        }
    }

    #[test]
    fn range_of_hand_computed_projectiles() {
        let g = 9.81;
        // From the plane itself at 45°: the textbook v²/g.
        let v = 10.0 / 2f64.sqrt();
        let r = projectile_range([0.0, -2.0], [v, v], g, 2.0);
        assert!((r - 100.0 / g).abs() < 1e-12, "{r}");
        // Horizontal from 1.25 m above the plane: T = sqrt(2h/g) = 0.5048 s.
        let r = projectile_range([0.3, -0.51], [8.0, 0.0], g, 1.76);
        assert!((r - 8.0 * (2.0 * 1.25 / g).sqrt()).abs() < 1e-12, "{r}");
        // Straight up lands where it started.
        assert_eq!(projectile_range([0.0, 0.0], [0.0, 5.0], g, 1.0), 0.0);
        // Thrown backward: negative.
        assert!(projectile_range([0.0, 0.0], [-3.0, 1.0], g, 1.0) < 0.0);
        // 11.21 m/s at 37.4° from 0.62 m above the shoulder, plane 1.76 m below it:
        // 14.9377 m (worked separately: T = (vy + sqrt(vy² + 2·g·2.38))/g = 1.6776 s).
        let (s, c) = 37.4f64.to_radians().sin_cos();
        let r = projectile_range([0.5, 0.62], [11.21 * c, 11.21 * s], g, 1.76);
        assert!((r - 14.937_740_77).abs() < 1e-8, "{r}");
        // Below the plane and falling: never crosses it going down from above.
        assert_eq!(
            projectile_range([0.0, -3.0], [1.0, -1.0], g, 1.0),
            f64::NEG_INFINITY
        );
    }

    #[test]
    fn velocity_and_acceleration_are_derivatives_of_position() {
        let chain = Chain {
            length_m: vec![0.35, 0.3, 0.17],
            cm_m: vec![0.15, 0.13, 0.09],
            mass_kg: vec![2.0, 1.3, 0.7],
            inertia_kg_m2: vec![0.03, 0.01, 0.0015],
            ball_m: 0.11,
            gravity_m_s2: 9.81,
        };
        // θ(t) = θ0 + ω t + α t²/2 for each joint.
        let th0 = [0.3, -0.8, 0.4];
        let om = [2.0, -5.0, 7.0];
        let al = [30.0, -50.0, 80.0];
        let state = |t: f64| {
            let mut y = vec![0.0; 6];
            for j in 0..3 {
                y[j] = th0[j] + om[j] * t + 0.5 * al[j] * t * t;
                y[3 + j] = om[j] + al[j] * t;
            }
            y
        };
        let h = 1e-6;
        let t = 0.01;
        let (p1, _) = chain.ball(&state(t + h));
        let (p0, _) = chain.ball(&state(t - h));
        let (_, v) = chain.ball(&state(t));
        for k in 0..2 {
            assert!(((p1[k] - p0[k]) / (2.0 * h) - v[k]).abs() < 1e-7);
        }
        let (_, v1) = chain.ball(&state(t + h));
        let (_, v0) = chain.ball(&state(t - h));
        let a = chain.point_acceleration(&state(t), &al, 2, chain.ball_m);
        for k in 0..2 {
            assert!(((v1[k] - v0[k]) / (2.0 * h) - a[k]).abs() < 1e-5);
        }
    }
}
