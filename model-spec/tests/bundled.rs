use std::path::Path;

use model_spec::{load_str, parse_spec, to_ron, BUNDLED_ARM};

#[test]
fn bundled_arm_loads() {
    let (_, m) = load_str(BUNDLED_ARM, Path::new("arm.ron")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.n_segments(), 3);
    assert_eq!(m.n_muscles(), 6);
    assert_eq!(m.state_dim(), 12);
}

#[test]
fn bundled_arm_round_trips() {
    let spec = parse_spec(BUNDLED_ARM, Path::new("arm.ron")).unwrap();
    let text = to_ron(&spec);
    let again =
        parse_spec(&text, Path::new("round-trip")).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(spec, again);
}
