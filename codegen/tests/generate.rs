use std::path::Path;

fn arm() -> model_spec::Model {
    model_spec::load_str(model_spec::BUNDLED_ARM, Path::new("arm.ron"))
        .unwrap()
        .1
}

#[test]
fn generates_the_bundled_arm() {
    let t0 = std::time::Instant::now();
    let sys = codegen::build(&arm()).unwrap();
    let src = codegen::render(&sys);
    eprintln!(
        "{} s, {} lines",
        t0.elapsed().as_secs_f64(),
        src.lines().count()
    );
    let f = sys.arena.count(&sys.rhs);
    let j = sys.arena.count(&sys.jacobian);
    eprintln!("nodes f {f} J {j} total {}", sys.arena.len());
    std::fs::write("/tmp/gen.rs", &src).unwrap();
}
