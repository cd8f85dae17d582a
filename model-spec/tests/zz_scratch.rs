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
#[test]
fn scratch2() {
    show(
        "typo-joint",
        &rep("viscosity_nm_s_per_rad: 0.2,", "viscosity: 0.2,"),
    );
    show(
        "dup",
        &rep(
            "            mass_kg: 1.312,\n",
            "            mass_kg: 1.312,\n            mass_kg: 1.312,\n",
        ),
    );
    show(
        "top-unknown",
        &rep(
            "    gravity_m_s2: 9.81,\n",
            "    gravity_m_s2: 9.81,\n    gravity: 9.81,\n",
        ),
    );
    show("top-missing", &rep("    gravity_m_s2: 9.81,\n", ""));
    show("rawident", &rep("mass_kg: 1.312", "r#mas_kg: 1.312"));
    show("unicode", &rep("mass_kg: 1.312", "mass_kg: 1.312, ¶µ"));
    show(
        "unclosed-ball",
        &rep(
            "        distance_from_proximal_m: 0.1134,\n    ),",
            "        distance_from_proximal_m: 0.1134,\n    ",
        ),
    );
    show("extra-open", &rep("    ball: (", "    ball: (("));
    show(
        "unbalanced-seg",
        &rep(
            "                flexion_sign: 1.0,\n            ),\n        ),",
            "                flexion_sign: 1.0,\n            ),\n        ",
        ),
    );
    show(
        "missing-bracket",
        &rep("    ],\n\n    // Reconstructed", "\n\n    // Reconstructed"),
    );
    show(
        "lastparen",
        BUNDLED_ARM.trim_end().strip_suffix(')').unwrap(),
    );
    show("missing-comma", &rep("mass_kg: 1.312,", "mass_kg: 1.312"));
    show(
        "enum",
        &rep(
            "side: Agonist,\n         sesh: 2.40",
            "side: Agonst,\n         sesh: 2.40",
        ),
    );
    show("structname", &rep("    ball: (", "    ball: Ball("));
}
#[test]
fn scratch3() {
    show(
        "extra-close",
        &rep(
            "                flexion_sign: 1.0,\n            ),\n        ),",
            "                flexion_sign: 1.0,\n            ),\n        ),\n        ),",
        ),
    );
    show(
        "bracket-in-comment-eof",
        &BUNDLED_ARM[..BUNDLED_ARM.find("ball: (").unwrap() + 7],
    );
    show(
        "crlf",
        &rep("mass_kg: 1.312", "mas_kg: 1.312").replace('\n', "\r\n"),
    );
    show("bom", &format!("\u{feff}{BUNDLED_ARM}"));
    show(
        "nonascii-name",
        &rep(
            "(name: \"EE\", joint: \"elbow\", side: Agonist,",
            "(name: \"ÉÉ\", joint: \"elbow\", side: Agonst,",
        ),
    );
}
#[test]
fn scratch4() {
    let mut s = parse_spec(&rep("mass_kg: 1.312", "mass_kg: NaN"), Path::new("arm.ron")).unwrap();
    println!(
        "nan-other: {:?}",
        apply_override(&mut s, "muscles.SE.mmax_nm=88").map_err(|e| e.to_string())
    );
    println!(
        "nan-self: {:?}",
        apply_override(&mut s, "segments.1.mass_kg=1.3").map_err(|e| e.to_string())
    );
    let mut s = parse_spec(BUNDLED_ARM, Path::new("arm.ron")).unwrap();
    println!(
        "off_s: {:?}",
        apply_override(&mut s, "schedule.0.off_s=0.4").map_err(|e| e.to_string())
    );
    println!(
        "nanval: {:?}",
        apply_override(&mut s, "schedule.0.on_s=NaN").map_err(|e| e.to_string())
    );
    println!(
        "empty: {:?}",
        apply_override(&mut s, "=3").map_err(|e| e.to_string())
    );
}
