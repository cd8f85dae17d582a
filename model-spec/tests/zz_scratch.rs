use model_spec::*;
use std::path::Path;
fn show(label: &str, t: &str) {
    match load_str(t, Path::new("arm.ron")) {
        Ok(_) => println!("{label}: OK"),
        Err(e) => println!("{label}: {e}\n   {e:?}"),
    }
}
fn rep(from: &str, to: &str) -> String {
    assert_eq!(BUNDLED_ARM.matches(from).count(), 1, "{from}");
    BUNDLED_ARM.replacen(from, to, 1)
}
#[test]
fn scratch() {
    show("typo", &rep("mass_kg: 1.312", "mas_kg: 1.312"));
    show("missing", &rep("            mass_kg: 1.312,\n", ""));
    show("wrongtype", &rep("mass_kg: 1.312", "mass_kg: \"heavy\""));
    show("wrongtype2", &rep("mass_kg: 1.312", "mass_kg: true"));
    show(
        "paren",
        &rep(
            "            inertia_about_cm_kg_m2: 0.010662,\n",
            "            inertia_about_cm_kg_m2: 0.010662,\n)",
        ),
    );
    show(
        "paren2",
        &rep("max_angle_rad: 0.0,  ", "max_angle_rad: (0.0,  "),
    );
    show("nan", &rep("mass_kg: 1.312", "mass_kg: NaN"));
    show("inf", &rep("mass_kg: 1.312", "mass_kg: -inf"));
    show(
        "enum",
        &rep(
            "side: Agonist,\n         sesh: 2.40",
            "side: Agonst,\n         sesh: 2.40",
        ),
    );
    show("trunc", &BUNDLED_ARM[..5000]);
    show("empty", "");
    show("int", &rep("mass_kg: 1.312", "mass_kg: 1"));
    show("trailing", &format!("{BUNDLED_ARM} x"));
}
