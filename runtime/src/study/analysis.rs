//! The mechanical analyses of one throw: the thesis's Appendix B (endpoint velocities,
//! muscular work, segmental energy, muscle moment and joint force power) and what its
//! Results chapters plot (joint torques and angular velocities, segmental angular
//! velocities, Figures R1-5 to R1-11; the release values of Tables R2-2 and R2-3).
//!
//! Everything is computed at every sample of a trajectory kept by
//! [`crate::simulate::throw::simulate`] with [`crate::simulate::throw::Detail::Trajectory`], for a chain of any
//! number of segments and muscles. Sign conventions (docs/model.md): x forward, y up,
//! origin at the shoulder; angles from the vertical, positive toward +x; a joint's
//! torque acts on the segment distal to it, and its reaction on the proximal one.
//!
//! Work is a quadrature of power on the sample grid, so it is only as accurate as the
//! grid is fine: 10 samples per 1 ms interval keep the work-energy balance of the
//! optimal throw to 1.4e-7 relative at a solver rtol of 1e-10 (runtime/tests/analysis.rs).

use std::fmt;
use std::io::{self, Write};

use model_spec::Model;
use serde::{Deserialize, Serialize};

use crate::model::dynamics::{ArmDynamics, MuscleOutput};
use crate::model::kinematics::{Chain, Vec2};
use crate::simulate::throw::Throw;

/// Why a throw cannot be analysed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AnalysisError {
    /// The throw was simulated with `Detail::Summary`: there is no motion to analyse.
    NoTrajectory,
    /// The throw, the model and the equations do not describe the same arm.
    Mismatch(String),
}

impl fmt::Display for AnalysisError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AnalysisError::NoTrajectory => f.write_str(
                "the throw kept no trajectory (simulate it with Detail::Trajectory to analyse it)",
            ),
            AnalysisError::Mismatch(s) => write!(f, "cannot analyse the throw: {s}"),
        }
    }
}

impl std::error::Error for AnalysisError {}

/// One joint through the throw. Torques act on the segment distal to the joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSeries {
    pub name: String,
    /// θ_j, relative to the proximal segment (rad).
    pub angle_rad: Vec<f64>,
    /// θ̇_j (rad/s).
    pub velocity_rad_s: Vec<f64>,
    /// θ̈_j from the equations of motion (rad/s²).
    pub acceleration_rad_s2: Vec<f64>,
    /// Σ ratio·s·M_total of the muscles crossing the joint (N·m): the net muscle torque.
    pub muscle_torque_nm: Vec<f64>,
    /// −b·θ̇ (N·m).
    pub viscous_torque_nm: Vec<f64>,
    /// Muscles plus viscosity: the joint's generalised force Q_j (N·m).
    pub net_torque_nm: Vec<f64>,
    /// −b·θ̇² (W, ≤ 0).
    pub viscous_power_w: Vec<f64>,
    /// Cumulative ∫ viscous power dt from t = 0 (J, ≤ 0).
    pub viscous_work_j: Vec<f64>,
    /// Force on the distal segment at this joint from the proximal side (N): Newton's
    /// law on the distal sub-chain, F_j = Σ_{i ≥ j} m_i (a_i − g).
    pub force_n: Vec<[f64; 2]>,
    /// Joint force power into the distal segment, F_j · v_joint (W; Winter's JFP).
    pub joint_force_power_w: Vec<f64>,
    /// Muscle moment power into the distal segment, Q_j · φ̇_distal (W; Winter's MMP,
    /// with the net joint moment, muscles and viscosity).
    pub muscle_moment_power_w: Vec<f64>,
    /// The moment's power into the proximal segment, −Q_j · φ̇_proximal (W); 0 at the
    /// first joint, whose proximal body (the trunk) does not move.
    pub proximal_moment_power_w: Vec<f64>,
}

/// One segment through the throw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentSeries {
    pub name: String,
    /// φ_i, from the vertical (rad).
    pub angle_rad: Vec<f64>,
    /// φ̇_i, the segmental angular velocity in the global frame (rad/s).
    pub angular_velocity_rad_s: Vec<f64>,
    /// From the shoulder (m).
    pub cm_position_m: Vec<[f64; 2]>,
    /// m/s.
    pub cm_velocity_m_s: Vec<[f64; 2]>,
    /// ½ m |v_cm|² (J).
    pub translational_ke_j: Vec<f64>,
    /// ½ I_cm φ̇² (J).
    pub rotational_ke_j: Vec<f64>,
    /// m g y_cm, from shoulder height (J).
    pub potential_j: Vec<f64>,
    /// Translational + rotational + potential (J).
    pub energy_j: Vec<f64>,
    /// The power flowing into the segment through its joints (W): joint force and
    /// moment power at its proximal joint, less those at its distal joint. Newton-Euler
    /// make this dE/dt exactly.
    pub power_in_w: Vec<f64>,
}

/// One muscle through the throw. Torques are in the muscle's action frame (positive pulls
/// the joint toward the muscle's side).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleSeries {
    pub name: String,
    /// Index of its own joint (the first it crosses).
    pub joint: usize,
    /// +1 agonist, −1 antagonist.
    pub sign: f64,
    /// ACT (0..1).
    pub activation: Vec<f64>,
    /// M_total = M_SEC + M_PEC (N·m).
    pub torque_nm: Vec<f64>,
    /// M_SEC = M_CC (N·m).
    pub sec_torque_nm: Vec<f64>,
    /// M_PEC (N·m).
    pub pec_torque_nm: Vec<f64>,
    /// s·M_total·ω (W), ω = Σ ratio·θ̇ over the joints it crosses (θ̇ of its one joint):
    /// the muscle's power on the chain.
    pub power_w: Vec<f64>,
    /// Cumulative work from t = 0 (J), and its positive and negative parts.
    pub work_j: Vec<f64>,
    pub positive_work_j: Vec<f64>,
    pub negative_work_j: Vec<f64>,
    /// The contractile component's angle in joint coordinates, θcc = s·c (rad): the
    /// joint's own angle while the muscle is passive.
    pub cc_angle_rad: Vec<f64>,
    /// ċ, the CC's angular velocity in the muscle's action frame, shortening positive
    /// (rad/s).
    pub cc_velocity_rad_s: Vec<f64>,
    /// The SEC's stretch in the muscle's action frame, c − s·θ (rad; positive stretched).
    pub sec_stretch_rad: Vec<f64>,
    /// M_SEC·ċ (W): the power the CC delivers (the CC and SEC carry one torque).
    pub cc_power_w: Vec<f64>,
    /// Cumulative CC work from t = 0 (J), and its positive (shortening) and negative
    /// (lengthening) parts: Figure D3-1's quantity.
    pub cc_work_j: Vec<f64>,
    pub cc_positive_work_j: Vec<f64>,
    pub cc_negative_work_j: Vec<f64>,
}

/// A point of the chain: the distal end of a segment, or the ball.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndpointSeries {
    /// The next joint's name for an inner segment's end, `fingertip` for the distal end
    /// of the last segment, `ball`.
    pub name: String,
    pub segment: usize,
    /// From the segment's proximal joint (m).
    pub distance_m: f64,
    /// m.
    pub position_m: Vec<[f64; 2]>,
    /// m/s.
    pub velocity_m_s: Vec<[f64; 2]>,
    /// Resultant |v| (m/s).
    pub speed_m_s: Vec<f64>,
}

/// Every analysis of one throw at every sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// s.
    pub times_s: Vec<f64>,
    /// Samples per release interval of the spec (the thesis's 1 ms).
    pub samples_per_interval: usize,
    /// Index of the release sample.
    pub release_sample: usize,
    pub joints: Vec<JointSeries>,
    pub segments: Vec<SegmentSeries>,
    pub muscles: Vec<MuscleSeries>,
    pub endpoints: Vec<EndpointSeries>,
    /// Σ segment energies (J).
    pub total_energy_j: Vec<f64>,
    /// Σ cumulative muscle work (J).
    pub muscle_work_j: Vec<f64>,
    /// Σ cumulative viscous work (J, ≤ 0).
    pub viscous_work_j: Vec<f64>,
}

/// Work of one muscle up to release (J).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleWork {
    pub muscle: String,
    pub positive_j: f64,
    pub negative_j: f64,
    pub net_j: f64,
}

/// One segment at release: Table R2-2's rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentAtRelease {
    pub segment: String,
    /// m, from the shoulder.
    pub cm_position_m: [f64; 2],
    /// m/s.
    pub cm_velocity_m_s: [f64; 2],
    /// rad/s, global frame.
    pub angular_velocity_rad_s: f64,
    /// J.
    pub translational_ke_j: f64,
    pub rotational_ke_j: f64,
    /// Translational + rotational (J).
    pub kinetic_j: f64,
    /// From shoulder height (J).
    pub potential_j: f64,
    /// J.
    pub total_j: f64,
}

/// The analyses at release, as the thesis tabulates them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReleaseSummary {
    /// s.
    pub time_s: f64,
    pub muscle_work: Vec<MuscleWork>,
    pub segments: Vec<SegmentAtRelease>,
    /// Σ segment energies at release minus at t = 0 (J).
    pub energy_gain_j: f64,
    /// Σ viscous work up to release (J, ≤ 0).
    pub viscous_work_j: f64,
    /// Resultant speed of each endpoint at release, in `Analysis::endpoints` order.
    pub endpoint_speeds: Vec<EndpointSpeed>,
}

/// One endpoint's resultant speed at release.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EndpointSpeed {
    pub endpoint: String,
    /// m/s.
    pub speed_m_s: f64,
}

/// Analyse a throw simulated with a trajectory, with the equations it was simulated with
/// (θ̈ and the muscle torques are evaluated from them at every sample).
pub fn analyse<D: ArmDynamics>(
    model: &Model,
    dynamics: &D,
    throw: &Throw,
) -> Result<Analysis, AnalysisError> {
    let traj = throw
        .trajectory
        .as_ref()
        .ok_or(AnalysisError::NoTrajectory)?;
    let n = model.n_segments();
    let nm = model.n_muscles();
    let mismatch = |s: String| Err(AnalysisError::Mismatch(s));
    if dynamics.n_joints() != n || dynamics.n_muscles() != nm {
        return mismatch(format!(
            "the equations have {} joints and {} muscles, the model {n} and {nm}",
            dynamics.n_joints(),
            dynamics.n_muscles()
        ));
    }
    for (k, mu) in model.muscles.iter().enumerate() {
        if dynamics.muscle_joint(k) != mu.joint || dynamics.muscle_sign(k) != mu.action_sign() {
            return mismatch(format!(
                "muscle {} crosses another joint or acts the other way in the equations",
                mu.name
            ));
        }
    }
    let dim = model.state_dim();
    if traj.dim != dim || traj.states.len() != traj.len() * dim {
        return mismatch(format!(
            "the trajectory's states have dimension {}, the model's {dim}",
            traj.dim
        ));
    }
    if traj.len() < 2 {
        return mismatch("the trajectory has fewer than two samples".into());
    }
    if traj.pieces.is_empty() {
        return mismatch("the trajectory carries no schedule pieces".into());
    }
    if throw.release_sample >= traj.len() {
        return mismatch(format!(
            "release sample {} is past the trajectory's {} samples",
            throw.release_sample,
            traj.len()
        ));
    }
    if !traj.times_s.windows(2).all(|w| w[1] > w[0]) {
        return mismatch("the sample times are not increasing".into());
    }

    let chain = Chain::from_model(model);
    let g = model.gravity_m_s2;
    let ns = traj.len();
    let times = traj.times_s.clone();
    let dt = times[1] - times[0];
    let samples_per_interval = ((model.sample_interval_s / dt).round() as usize).max(1);

    let mut joints: Vec<JointSeries> = model
        .segments
        .iter()
        .map(|s| JointSeries {
            name: s.joint.name.clone(),
            angle_rad: Vec::with_capacity(ns),
            velocity_rad_s: Vec::with_capacity(ns),
            acceleration_rad_s2: Vec::with_capacity(ns),
            muscle_torque_nm: Vec::with_capacity(ns),
            viscous_torque_nm: Vec::with_capacity(ns),
            net_torque_nm: Vec::with_capacity(ns),
            viscous_power_w: Vec::with_capacity(ns),
            viscous_work_j: Vec::new(),
            force_n: Vec::with_capacity(ns),
            joint_force_power_w: Vec::with_capacity(ns),
            muscle_moment_power_w: Vec::with_capacity(ns),
            proximal_moment_power_w: Vec::with_capacity(ns),
        })
        .collect();
    let mut segments: Vec<SegmentSeries> = model
        .segments
        .iter()
        .map(|s| SegmentSeries {
            name: s.name.clone(),
            angle_rad: Vec::with_capacity(ns),
            angular_velocity_rad_s: Vec::with_capacity(ns),
            cm_position_m: Vec::with_capacity(ns),
            cm_velocity_m_s: Vec::with_capacity(ns),
            translational_ke_j: Vec::with_capacity(ns),
            rotational_ke_j: Vec::with_capacity(ns),
            potential_j: Vec::with_capacity(ns),
            energy_j: Vec::with_capacity(ns),
            power_in_w: Vec::with_capacity(ns),
        })
        .collect();
    let mut muscles: Vec<MuscleSeries> = model
        .muscles
        .iter()
        .map(|m| MuscleSeries {
            name: m.name.clone(),
            joint: m.joint,
            sign: m.action_sign(),
            activation: Vec::with_capacity(ns),
            torque_nm: Vec::with_capacity(ns),
            sec_torque_nm: Vec::with_capacity(ns),
            pec_torque_nm: Vec::with_capacity(ns),
            power_w: Vec::with_capacity(ns),
            work_j: Vec::new(),
            positive_work_j: Vec::new(),
            negative_work_j: Vec::new(),
            cc_angle_rad: Vec::with_capacity(ns),
            cc_velocity_rad_s: Vec::with_capacity(ns),
            sec_stretch_rad: Vec::with_capacity(ns),
            cc_power_w: Vec::with_capacity(ns),
            cc_work_j: Vec::new(),
            cc_positive_work_j: Vec::new(),
            cc_negative_work_j: Vec::new(),
        })
        .collect();
    let mut endpoints: Vec<EndpointSeries> = (0..n)
        .map(|i| EndpointSeries {
            name: if i + 1 < n {
                model.segments[i + 1].joint.name.clone()
            } else {
                "fingertip".to_string()
            },
            segment: i,
            distance_m: chain.length_m[i],
            position_m: Vec::with_capacity(ns),
            velocity_m_s: Vec::with_capacity(ns),
            speed_m_s: Vec::with_capacity(ns),
        })
        .collect();
    endpoints.push(EndpointSeries {
        name: "ball".to_string(),
        segment: n - 1,
        distance_m: chain.ball_m,
        position_m: Vec::with_capacity(ns),
        velocity_m_s: Vec::with_capacity(ns),
        speed_m_s: Vec::with_capacity(ns),
    });
    let mut total_energy_j = Vec::with_capacity(ns);

    let mut dy = vec![0.0; dim];
    let mut out = vec![MuscleOutput::default(); nm];
    let mut q = vec![0.0; n];
    let mut force = vec![[0.0; 2]; n];
    let mut joint_vel: Vec<Vec2> = vec![[0.0; 2]; n];
    for k in 0..ns {
        let t = times[k];
        let y = traj.state(k);
        let phases = traj
            .phases_at(t)
            .ok_or_else(|| AnalysisError::Mismatch("no schedule pieces".into()))?;
        if phases.len() != nm {
            return mismatch(format!(
                "the schedule's pieces have {} muscles, the model {nm}",
                phases.len()
            ));
        }
        dynamics.rhs(t, y, phases, &mut dy);
        dynamics.muscle_outputs(t, y, phases, &mut out);
        let theta_ddot = &dy[n..2 * n];
        let (phi, phi_dot) = chain.absolute(y);

        // Torques and muscle power.
        q.iter_mut().for_each(|x| *x = 0.0);
        for (m, ms) in muscles.iter_mut().enumerate() {
            let o = out[m];
            ms.activation.push(o.activation);
            ms.torque_nm.push(o.torque_nm);
            ms.sec_torque_nm.push(o.sec_torque_nm);
            ms.pec_torque_nm.push(o.pec_torque_nm);
            // A muscle crossing several joints (docs/model.md): its angle and angular
            // velocity are the ratio-weighted sums over its joints, its power is s·M·ω_m,
            // and it applies ratio × its torque at each joint. One joint: ratio 1, exactly
            // the joint's angle, velocity and torque.
            let mu = &model.muscles[m];
            ms.power_w
                .push(ms.sign * o.torque_nm * mu.angle(&y[n..2 * n]));
            let c = y[2 * n + m];
            ms.cc_angle_rad.push(ms.sign * c);
            ms.cc_velocity_rad_s.push(o.cc_velocity_rad_s);
            ms.sec_stretch_rad.push(c - ms.sign * mu.angle(&y[..n]));
            ms.cc_power_w.push(o.sec_torque_nm * o.cc_velocity_rad_s);
            for c in &mu.crossings {
                q[c.joint] += c.ratio * (ms.sign * o.torque_nm);
            }
        }

        // Segments: CM kinematics and energies; the CM accelerations feed the joint forces.
        let mut cm_acc: Vec<Vec2> = Vec::with_capacity(n);
        let mut energy = 0.0;
        for (i, seg) in segments.iter_mut().enumerate() {
            let (p, v) = chain.point(y, i, chain.cm_m[i]);
            cm_acc.push(chain.point_acceleration(y, theta_ddot, i, chain.cm_m[i]));
            let m = chain.mass_kg[i];
            let tke = 0.5 * m * (v[0] * v[0] + v[1] * v[1]);
            let rke = 0.5 * chain.inertia_kg_m2[i] * phi_dot[i] * phi_dot[i];
            let pe = m * g * p[1];
            seg.angle_rad.push(phi[i]);
            seg.angular_velocity_rad_s.push(phi_dot[i]);
            seg.cm_position_m.push(p);
            seg.cm_velocity_m_s.push(v);
            seg.translational_ke_j.push(tke);
            seg.rotational_ke_j.push(rke);
            seg.potential_j.push(pe);
            seg.energy_j.push(tke + rke + pe);
            energy += tke + rke + pe;
        }
        total_energy_j.push(energy);

        // Joint forces from the distal end inward: F_j = F_{j+1} + m_j (a_j − g).
        let mut acc_force = [0.0; 2];
        for i in (0..n).rev() {
            let m = chain.mass_kg[i];
            acc_force[0] += m * cm_acc[i][0];
            acc_force[1] += m * (cm_acc[i][1] + g);
            force[i] = acc_force;
        }

        // Joints.
        for (j, js) in joints.iter_mut().enumerate() {
            let b = model.segments[j].joint.viscosity_nm_s_per_rad;
            let w = y[n + j];
            let visc = -b * w;
            let net = q[j] + visc;
            joint_vel[j] = if j == 0 {
                [0.0; 2]
            } else {
                chain.point(y, j - 1, chain.length_m[j - 1]).1
            };
            let jfp = force[j][0] * joint_vel[j][0] + force[j][1] * joint_vel[j][1];
            js.angle_rad.push(y[j]);
            js.velocity_rad_s.push(w);
            js.acceleration_rad_s2.push(theta_ddot[j]);
            js.muscle_torque_nm.push(q[j]);
            js.viscous_torque_nm.push(visc);
            js.net_torque_nm.push(net);
            js.viscous_power_w.push(visc * w);
            js.force_n.push(force[j]);
            js.joint_force_power_w.push(jfp);
            js.muscle_moment_power_w.push(net * phi_dot[j]);
            js.proximal_moment_power_w
                .push(if j == 0 { 0.0 } else { -net * phi_dot[j - 1] });
        }
        for (i, seg) in segments.iter_mut().enumerate() {
            let mut p = joints[i].joint_force_power_w[k] + joints[i].muscle_moment_power_w[k];
            if i + 1 < n {
                p += -joints[i + 1].joint_force_power_w[k]
                    + joints[i + 1].proximal_moment_power_w[k];
            }
            seg.power_in_w.push(p);
        }

        for e in endpoints.iter_mut() {
            let (p, v) = chain.point(y, e.segment, e.distance_m);
            e.position_m.push(p);
            e.velocity_m_s.push(v);
            e.speed_m_s.push((v[0] * v[0] + v[1] * v[1]).sqrt());
        }
    }

    // Work: quadrature of power on the sample grid.
    let mut muscle_work_j = vec![0.0; ns];
    for ms in muscles.iter_mut() {
        let w = cumulative_integral(&times, &ms.power_w);
        for (acc, x) in muscle_work_j.iter_mut().zip(&w.net) {
            *acc += x;
        }
        ms.work_j = w.net;
        ms.positive_work_j = w.positive;
        ms.negative_work_j = w.negative;
        let cc = cumulative_integral(&times, &ms.cc_power_w);
        ms.cc_work_j = cc.net;
        ms.cc_positive_work_j = cc.positive;
        ms.cc_negative_work_j = cc.negative;
    }
    let mut viscous_work_j = vec![0.0; ns];
    for js in joints.iter_mut() {
        let w = cumulative_integral(&times, &js.viscous_power_w);
        for (acc, x) in viscous_work_j.iter_mut().zip(&w.net) {
            *acc += x;
        }
        js.viscous_work_j = w.net;
    }

    Ok(Analysis {
        times_s: times,
        samples_per_interval,
        release_sample: throw.release_sample,
        joints,
        segments,
        muscles,
        endpoints,
        total_energy_j,
        muscle_work_j,
        viscous_work_j,
    })
}

/// A cumulative integral and its positive and negative parts (net = positive + negative).
struct Cumulative {
    net: Vec<f64>,
    positive: Vec<f64>,
    negative: Vec<f64>,
}

/// ∫ over [a, b] of the quadratic through (x_i, f_i), i = 0, 1, 2.
fn quadratic_integral(x: [f64; 3], f: [f64; 3], a: f64, b: f64) -> f64 {
    // Newton form about x0: p = f0 + d1·u + d2·u·(u − u1), u = x − x0.
    let u1 = x[1] - x[0];
    let d1 = (f[1] - f[0]) / u1;
    let d2 = ((f[2] - f[1]) / (x[2] - x[1]) - d1) / (x[2] - x[0]);
    let prim = |at: f64| {
        let u = at - x[0];
        f[0] * u + d1 * u * u / 2.0 + d2 * (u * u * u / 3.0 - u1 * u * u / 2.0)
    };
    prim(b) - prim(a)
}

/// Cumulative ∫ f dt over the samples. Each interval is the mean of the two quadratics
/// through it and a neighbour on either side (the four-point cubic rule on a uniform grid,
/// fourth order), one quadratic at the ends. Where f changes sign inside an interval the
/// interval is split at the root of its chord instead (second order locally, and only a
/// few intervals), so that the positive and negative parts are meaningful; net is their
/// sum.
fn cumulative_integral(t: &[f64], f: &[f64]) -> Cumulative {
    let n = t.len();
    let mut net = vec![0.0; n];
    let mut positive = vec![0.0; n];
    let mut negative = vec![0.0; n];
    for k in 0..n.saturating_sub(1) {
        let (a, b) = (t[k], t[k + 1]);
        let (fa, fb) = (f[k], f[k + 1]);
        let (pos, neg) = if fa * fb < 0.0 {
            let root = a + (b - a) * fa / (fa - fb);
            let left = 0.5 * fa * (root - a);
            let right = 0.5 * fb * (b - root);
            if fa > 0.0 {
                (left, right)
            } else {
                (right, left)
            }
        } else {
            let mut sum = 0.0;
            let mut count = 0.0;
            if k >= 1 {
                sum += quadratic_integral([t[k - 1], a, b], [f[k - 1], fa, fb], a, b);
                count += 1.0;
            }
            if k + 2 < n {
                sum += quadratic_integral([a, b, t[k + 2]], [fa, fb, f[k + 2]], a, b);
                count += 1.0;
            }
            let v = if count > 0.0 {
                sum / count
            } else {
                0.5 * (fa + fb) * (b - a)
            };
            if fa + fb >= 0.0 {
                (v, 0.0)
            } else {
                (0.0, v)
            }
        };
        positive[k + 1] = positive[k] + pos;
        negative[k + 1] = negative[k] + neg;
        net[k + 1] = positive[k + 1] + negative[k + 1];
    }
    Cumulative {
        net,
        positive,
        negative,
    }
}

impl Analysis {
    pub fn len(&self) -> usize {
        self.times_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.times_s.is_empty()
    }

    /// s.
    pub fn release_time_s(&self) -> f64 {
        self.times_s[self.release_sample]
    }

    /// The tabulated values at release.
    pub fn at_release(&self) -> ReleaseSummary {
        let k = self.release_sample;
        ReleaseSummary {
            time_s: self.times_s[k],
            muscle_work: self
                .muscles
                .iter()
                .map(|m| MuscleWork {
                    muscle: m.name.clone(),
                    positive_j: m.positive_work_j[k],
                    negative_j: m.negative_work_j[k],
                    net_j: m.work_j[k],
                })
                .collect(),
            segments: self
                .segments
                .iter()
                .map(|s| SegmentAtRelease {
                    segment: s.name.clone(),
                    cm_position_m: s.cm_position_m[k],
                    cm_velocity_m_s: s.cm_velocity_m_s[k],
                    angular_velocity_rad_s: s.angular_velocity_rad_s[k],
                    translational_ke_j: s.translational_ke_j[k],
                    rotational_ke_j: s.rotational_ke_j[k],
                    kinetic_j: s.translational_ke_j[k] + s.rotational_ke_j[k],
                    potential_j: s.potential_j[k],
                    total_j: s.energy_j[k],
                })
                .collect(),
            energy_gain_j: self.total_energy_j[k] - self.total_energy_j[0],
            viscous_work_j: self.viscous_work_j[k],
            endpoint_speeds: self
                .endpoints
                .iter()
                .map(|e| EndpointSpeed {
                    endpoint: e.name.clone(),
                    speed_m_s: e.speed_m_s[k],
                })
                .collect(),
        }
    }

    /// The CSV columns, with units in the names.
    pub fn csv_header(&self) -> Vec<String> {
        let mut h = vec!["t_s".to_string()];
        for j in &self.joints {
            let n = &j.name;
            for c in [
                "angle_rad",
                "velocity_rad_s",
                "acceleration_rad_s2",
                "muscle_torque_nm",
                "viscous_torque_nm",
                "net_torque_nm",
                "viscous_power_w",
                "viscous_work_j",
                "force_x_n",
                "force_y_n",
                "joint_force_power_w",
                "muscle_moment_power_w",
                "proximal_moment_power_w",
            ] {
                h.push(format!("{n}_{c}"));
            }
        }
        for s in &self.segments {
            let n = &s.name;
            for c in [
                "angle_rad",
                "angular_velocity_rad_s",
                "cm_x_m",
                "cm_y_m",
                "cm_vx_m_s",
                "cm_vy_m_s",
                "translational_ke_j",
                "rotational_ke_j",
                "potential_j",
                "energy_j",
                "power_in_w",
            ] {
                h.push(format!("{n}_{c}"));
            }
        }
        for m in &self.muscles {
            let n = &m.name;
            for c in [
                "activation",
                "torque_nm",
                "sec_torque_nm",
                "pec_torque_nm",
                "power_w",
                "work_j",
                "positive_work_j",
                "negative_work_j",
                "cc_angle_rad",
                "cc_velocity_rad_s",
                "sec_stretch_rad",
                "cc_power_w",
                "cc_work_j",
                "cc_positive_work_j",
                "cc_negative_work_j",
            ] {
                h.push(format!("{n}_{c}"));
            }
        }
        for e in &self.endpoints {
            let n = &e.name;
            for c in ["x_m", "y_m", "vx_m_s", "vy_m_s", "speed_m_s"] {
                h.push(format!("{n}_{c}"));
            }
        }
        h.extend(
            ["total_energy_j", "muscle_work_j", "viscous_work_j"]
                .iter()
                .map(|s| s.to_string()),
        );
        h
    }

    /// One CSV row's values, in `csv_header` order.
    pub fn csv_row(&self, k: usize) -> Vec<f64> {
        let mut r = vec![self.times_s[k]];
        for j in &self.joints {
            r.extend([
                j.angle_rad[k],
                j.velocity_rad_s[k],
                j.acceleration_rad_s2[k],
                j.muscle_torque_nm[k],
                j.viscous_torque_nm[k],
                j.net_torque_nm[k],
                j.viscous_power_w[k],
                j.viscous_work_j[k],
                j.force_n[k][0],
                j.force_n[k][1],
                j.joint_force_power_w[k],
                j.muscle_moment_power_w[k],
                j.proximal_moment_power_w[k],
            ]);
        }
        for s in &self.segments {
            r.extend([
                s.angle_rad[k],
                s.angular_velocity_rad_s[k],
                s.cm_position_m[k][0],
                s.cm_position_m[k][1],
                s.cm_velocity_m_s[k][0],
                s.cm_velocity_m_s[k][1],
                s.translational_ke_j[k],
                s.rotational_ke_j[k],
                s.potential_j[k],
                s.energy_j[k],
                s.power_in_w[k],
            ]);
        }
        for m in &self.muscles {
            r.extend([
                m.activation[k],
                m.torque_nm[k],
                m.sec_torque_nm[k],
                m.pec_torque_nm[k],
                m.power_w[k],
                m.work_j[k],
                m.positive_work_j[k],
                m.negative_work_j[k],
                m.cc_angle_rad[k],
                m.cc_velocity_rad_s[k],
                m.sec_stretch_rad[k],
                m.cc_power_w[k],
                m.cc_work_j[k],
                m.cc_positive_work_j[k],
                m.cc_negative_work_j[k],
            ]);
        }
        for e in &self.endpoints {
            r.extend([
                e.position_m[k][0],
                e.position_m[k][1],
                e.velocity_m_s[k][0],
                e.velocity_m_s[k][1],
                e.speed_m_s[k],
            ]);
        }
        r.extend([
            self.total_energy_j[k],
            self.muscle_work_j[k],
            self.viscous_work_j[k],
        ]);
        r
    }

    /// Write the analyses as CSV, one row every `stride` samples (1 = every sample;
    /// `samples_per_interval` = the thesis's 1 ms grid, release included).
    pub fn write_csv<W: Write>(&self, mut w: W, stride: usize) -> io::Result<()> {
        writeln!(w, "{}", self.csv_header().join(","))?;
        let stride = stride.max(1);
        let mut line = String::new();
        for k in (0..self.len()).step_by(stride) {
            line.clear();
            for (i, x) in self.csv_row(k).iter().enumerate() {
                if i > 0 {
                    line.push(',');
                }
                push_number(&mut line, *x);
            }
            writeln!(w, "{line}")?;
        }
        Ok(())
    }
}

/// The shortest representation that reads back exactly, in plain notation unless the
/// number is very small or large.
fn push_number(s: &mut String, x: f64) {
    use std::fmt::Write as _;
    let a = x.abs();
    let _ = if x == 0.0 || (1e-4..1e15).contains(&a) {
        write!(s, "{x}")
    } else {
        write!(s, "{x:e}")
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cumulative_integral_is_exact_for_cubics_and_splits_signs() {
        let t: Vec<f64> = (0..=40).map(|k| k as f64 * 0.025).collect();
        // f = 1 − 3t + t³ on [0, 1]: ∫ = 1 − 1.5 + 0.25 = −0.25; it changes sign once.
        let f: Vec<f64> = t.iter().map(|&x| 1.0 - 3.0 * x + x * x * x).collect();
        let c = cumulative_integral(&t, &f);
        let last = *c.net.last().unwrap();
        assert!((last + 0.25).abs() < 1e-5, "{last}");
        // The root of 1 − 3t + t³ in [0, 1] is t ≈ 0.3472963553; positive part ∫0^r f.
        let r: f64 = 0.347_296_355_3;
        let pos = r - 1.5 * r * r + r.powi(4) / 4.0;
        assert!((c.positive.last().unwrap() - pos).abs() < 1e-4);
        assert!((c.negative.last().unwrap() - (-0.25 - pos)).abs() < 1e-4);
        // Away from the crossing and the ends (where one quadratic is used) the rule is
        // exact for cubics: t = 0.4 (after the root) to 0.975 (before the last interval).
        let exact = |x: f64| x - 1.5 * x * x + x.powi(4) / 4.0;
        let part = c.net[39] - c.net[16];
        assert!((part - (exact(0.975) - exact(0.4))).abs() < 1e-13, "{part}");
    }

    #[test]
    fn csv_numbers_read_back() {
        for x in [0.0, 1.5, -2.25e-9, 3.0e20, 0.1 + 0.2, -123.456] {
            let mut s = String::new();
            push_number(&mut s, x);
            assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
        }
    }
}
