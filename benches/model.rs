//! f and ∂f/∂y of the bundled arm, generated against hand-written (ns per call), and
//! the linear algebra of one Rosenbrock step: the block solve against the dense LU.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use lanes::F64s;
use rosenbrock::linalg::{Backend, MechanicalBlocks, Stack};
use runtime::model::dynamics::{initial_state, ArmDynamics};
use runtime::model::generated::arm::{Arm, DIM, N_JOINTS, N_MUSCLES};
use runtime::model::reference::ReferenceArm;
use runtime::model::schedule::{model_pieces, MusclePhase};

fn bench(c: &mut Criterion) {
    let m = model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron"))
        .unwrap()
        .1;
    let gen = Arm::from_model(&m).unwrap();
    let reference = ReferenceArm::new(&m).unwrap();
    // A state in the middle of the optimal throw's agonist phase (all muscles active).
    let pieces = model_pieces(&m, &m.schedule);
    let piece = pieces
        .iter()
        .find(|p| p.start_s >= 0.28)
        .unwrap_or(&pieces[0]);
    let t = piece.start_s + 0.01;
    let mut y = initial_state(&m);
    for (j, v) in [(0, 0.5), (1, -1.2), (2, 0.1), (3, 4.0), (4, 12.0), (5, 3.0)] {
        y[j] = v;
    }
    for k in 0..m.n_muscles() {
        y[2 * N_JOINTS + k] = m.muscles[k].action_sign() * y[m.muscles[k].joint] + 0.05;
    }
    let ph = &piece.muscles;
    let mut dy = vec![0.0; DIM];
    let mut jac = vec![0.0; DIM * DIM];

    let mut g = c.benchmark_group("arm f and Jacobian");
    g.bench_function("f generated", |b| {
        b.iter(|| ArmDynamics::rhs(&gen, black_box(t), black_box(&y), ph, &mut dy))
    });
    g.bench_function("f hand-written", |b| {
        b.iter(|| reference.rhs(black_box(t), black_box(&y), ph, &mut dy))
    });
    g.bench_function("df/dy generated (exact)", |b| {
        b.iter(|| ArmDynamics::jacobian(&gen, black_box(t), black_box(&y), ph, &mut jac))
    });
    g.bench_function("df/dy hand-written (finite differences)", |b| {
        b.iter(|| reference.jacobian(black_box(t), black_box(&y), ph, &mut jac))
    });
    let mut dfdt = vec![0.0; DIM];
    g.bench_function("df/dt generated", |b| {
        b.iter(|| ArmDynamics::time_derivative(&gen, black_box(t), black_box(&y), ph, &mut dfdt))
    });
    g.bench_function(
        "df/dy and df/dt generated, one body (a step's start)",
        |b| {
            b.iter(|| {
                ArmDynamics::jacobian_and_time_derivative(
                    &gen,
                    black_box(t),
                    black_box(&y),
                    ph,
                    &mut jac,
                    &mut dfdt,
                )
            })
        },
    );
    let mut torques = vec![0.0; m.n_muscles()];
    g.bench_function("muscle torques generated (limit checks)", |b| {
        b.iter(|| ArmDynamics::muscle_torques(&gen, black_box(t), black_box(&y), ph, &mut torques))
    });
    g.finish();

    // The same, for 8 throws at once in SIMD lanes (runtime::simulate::lanes), each lane at
    // its own time in the same piece: per call, so divide by 8 for the cost per throw.
    const L: usize = 8;
    let tl = F64s::<L>::from_fn(|l| t + 1e-3 * l as f64);
    let yl: [F64s<L>; DIM] = std::array::from_fn(|k| F64s::from_fn(|l| y[k] + 1e-3 * l as f64));
    let phl: [MusclePhase<F64s<L>>; N_MUSCLES] =
        std::array::from_fn(|m| MusclePhase::from_fn(|_| &ph[m]));
    let zero = F64s::splat(0.0);
    let mut dyl = [zero; DIM];
    let mut jacl = [zero; DIM * DIM];
    let mut dfdtl = [zero; DIM];
    let mut g = c.benchmark_group("arm f and Jacobian, 8 throws in SIMD lanes");
    g.bench_function("f", |b| {
        b.iter(|| gen.rhs(black_box(tl), black_box(&yl), &phl, &mut dyl))
    });
    g.bench_function("df/dy", |b| {
        b.iter(|| gen.jacobian(black_box(tl), black_box(&yl), &phl, &mut jacl))
    });
    g.bench_function("df/dt", |b| {
        b.iter(|| gen.time_derivative(black_box(tl), black_box(&yl), &phl, &mut dfdtl))
    });
    g.bench_function("df/dy and df/dt, one body (a step's start)", |b| {
        b.iter(|| {
            gen.jacobian_and_time_derivative(
                black_box(tl),
                black_box(&yl),
                &phl,
                &mut jacl,
                &mut dfdtl,
            )
        })
    });
    let mut tq = [zero; N_MUSCLES];
    g.bench_function("muscle torques (limit checks)", |b| {
        b.iter(|| gen.muscle_torques(black_box(tl), black_box(&yl), &phl, &mut tq))
    });
    g.finish();

    ArmDynamics::jacobian(&gen, t, &y, ph, &mut jac);
    let shift = 1.0 / (1e-3 * 0.2);
    let mut g = c.benchmark_group("W = I/(h gamma) - J, 12 states");
    let mut blocks = MechanicalBlocks::<DIM, N_JOINTS>::new(DIM);
    blocks.jacobian_mut().copy_from_slice(&jac);
    let mut dense = Stack::<DIM>::new(DIM);
    dense.jacobian_mut().copy_from_slice(&jac);
    g.bench_function("factor, block (Schur on joints)", |b| {
        b.iter(|| blocks.factor(black_box(shift)).unwrap())
    });
    g.bench_function("factor, dense LU", |b| {
        b.iter(|| dense.factor(black_box(shift)).unwrap())
    });
    let rhs: Vec<f64> = (0..DIM).map(|i| (i as f64).sin()).collect();
    let mut v = rhs.clone();
    g.bench_function("solve, block", |b| {
        b.iter(|| {
            v.copy_from_slice(&rhs);
            blocks.solve(black_box(&mut v))
        })
    });
    g.bench_function("solve, dense LU", |b| {
        b.iter(|| {
            v.copy_from_slice(&rhs);
            dense.solve(black_box(&mut v))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
