//! Nothing a file contains makes loading panic: the bundled spec, mutated at random and
//! exhaustively (every single-byte deletion, every truncation), always gives a spec or a
//! located error that starts with the file name.

use std::path::Path;

use model_spec::{apply_override, check, load_str, parse_spec, to_ron, SpecError, BUNDLED_ARM};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::FileFailurePersistence;

const FILE: &str = "mutated/arm.ron";

/// Load `text` and check what comes back is sane; returns whether it loaded.
fn assert_sane(text: &str) -> bool {
    match load_str(text, Path::new(FILE)) {
        Ok((spec, model)) => {
            // A valid spec survives being written back.
            let again = parse_spec(&to_ron(&spec), Path::new(FILE))
                .unwrap_or_else(|e| panic!("written back, the spec does not parse: {e}"));
            assert_eq!(again, spec);
            assert_eq!(model.n_segments(), spec.segments.len());
            true
        }
        Err(e) => {
            let shown = e.to_string();
            assert!(
                shown.starts_with(FILE) && shown.len() > FILE.len() + 2,
                "{shown:?}"
            );
            match &e {
                SpecError::Parse {
                    line,
                    column,
                    message,
                    ..
                } => {
                    assert!(!message.is_empty());
                    // The position is in the text (or just past its end).
                    let lines: Vec<&str> = text.split('\n').collect();
                    assert!(*line >= 1 && *line <= lines.len(), "{shown}");
                    let width = lines[line - 1].chars().count();
                    assert!(*column >= 1 && *column <= width + 1, "{shown}");
                }
                SpecError::Invalid { violations, .. } => assert!(!violations.is_empty()),
                other => panic!("unexpected error kind: {other:?}"),
            }
            false
        }
    }
}

/// Tokens a number is replaced with: the extremes, non-finite forms ron reads and forms
/// it does not.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-0.0",
    "1",
    "-1",
    "1e308",
    "-1e308",
    "1e999",
    "-1e999",
    "4.9e-324",
    "1e-400",
    "1.7976931348623157e308",
    "99999999999999999999999999",
    "-99999999999999999999999999",
    "NaN",
    "-NaN",
    "+NaN",
    "inf",
    "-inf",
    "+inf",
    "nan",
    "infinity",
    "NaNa",
    "1_000",
    "1__0.0",
    "0x10",
    "0b101",
    "0o17",
    "1e",
    "1e+",
    ".",
    "-",
    "+",
    "--1",
    "-.5",
    "5.",
    ".5e3",
    "1.2.3",
    "\"1\"",
    "true",
    "()",
    "Some(1)",
    "None",
];

/// RON punctuation and keywords, alone or in the combinations that matter.
const PUNCTUATION: &[&str] = &[
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "\"",
    "'",
    "/",
    "//",
    "/*",
    "*/",
    "#",
    "#!",
    "#![enable(implicit_some)]",
    "r#",
    "r\"",
    "\\",
    "\n",
    "\r\n",
    "\t",
    " ",
    "Some(",
    "None",
    "()",
    ",,",
    "::",
    "_",
    "-",
    "+",
    ".",
    "e",
    "\u{feff}",
    "é",
    "\0",
];

#[derive(Debug, Clone)]
enum Mutation {
    Delete {
        at: Index,
        len: usize,
    },
    InsertBytes {
        at: Index,
        bytes: Vec<u8>,
    },
    InsertAscii {
        at: Index,
        text: String,
    },
    InsertPunctuation {
        at: Index,
        token: Index,
        count: usize,
    },
    DuplicateLine {
        line: Index,
    },
    ReplaceNumber {
        nth: Index,
        with: Index,
    },
    ReplaceNumberRandom {
        nth: Index,
        with: f64,
    },
    SwapLines {
        a: Index,
        b: Index,
    },
    Truncate {
        at: Index,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<Index>(), 1..64usize).prop_map(|(at, len)| Mutation::Delete { at, len }),
        (any::<Index>(), prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(at, bytes)| Mutation::InsertBytes { at, bytes }),
        (any::<Index>(), "[ -~]{1,12}").prop_map(|(at, text)| Mutation::InsertAscii { at, text }),
        (any::<Index>(), any::<Index>(), 1..4usize)
            .prop_map(|(at, token, count)| { Mutation::InsertPunctuation { at, token, count } }),
        any::<Index>().prop_map(|line| Mutation::DuplicateLine { line }),
        (any::<Index>(), any::<Index>())
            .prop_map(|(nth, with)| Mutation::ReplaceNumber { nth, with }),
        (any::<Index>(), any::<f64>())
            .prop_map(|(nth, with)| Mutation::ReplaceNumberRandom { nth, with }),
        (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Mutation::SwapLines { a, b }),
        any::<Index>().prop_map(|at| Mutation::Truncate { at }),
    ]
}

/// Byte ranges of the numbers in `text`: a digit, or a sign before one, and what follows.
fn numbers(text: &[u8]) -> Vec<(usize, usize)> {
    let mut found = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let starts = text[i].is_ascii_digit()
            || (matches!(text[i], b'-' | b'+') && text.get(i + 1).is_some_and(u8::is_ascii_digit));
        let inside_word = i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if starts && !inside_word {
            let mut end = i + 1;
            while end < text.len()
                && (text[end].is_ascii_digit()
                    || matches!(text[end], b'.' | b'e' | b'E' | b'_')
                    || (matches!(text[end], b'-' | b'+') && matches!(text[end - 1], b'e' | b'E')))
            {
                end += 1;
            }
            found.push((i, end));
            i = end;
        } else {
            i += 1;
        }
    }
    found
}

fn lines(text: &[u8]) -> Vec<Vec<u8>> {
    text.split_inclusive(|&b| b == b'\n')
        .map(<[u8]>::to_vec)
        .collect()
}

fn apply(text: &mut Vec<u8>, m: &Mutation) {
    let n = text.len();
    match m {
        Mutation::Delete { at, len } => {
            if n > 0 {
                let start = at.index(n);
                text.drain(start..(start + len).min(n));
            }
        }
        Mutation::InsertBytes { at, bytes } => {
            let at = at.index(n + 1);
            text.splice(at..at, bytes.iter().copied());
        }
        Mutation::InsertAscii { at, text: s } => {
            let at = at.index(n + 1);
            text.splice(at..at, s.bytes());
        }
        Mutation::InsertPunctuation { at, token, count } => {
            let at = at.index(n + 1);
            let token = PUNCTUATION[token.index(PUNCTUATION.len())].repeat(*count);
            text.splice(at..at, token.bytes());
        }
        Mutation::DuplicateLine { line } => {
            let mut ls = lines(text);
            if !ls.is_empty() {
                let i = line.index(ls.len());
                let copy = ls[i].clone();
                ls.insert(i, copy);
                *text = ls.concat();
            }
        }
        Mutation::ReplaceNumber { nth, with } => {
            let nums = numbers(text);
            if !nums.is_empty() {
                let (s, e) = nums[nth.index(nums.len())];
                let token = NUMBERS[with.index(NUMBERS.len())];
                text.splice(s..e, token.bytes());
            }
        }
        Mutation::ReplaceNumberRandom { nth, with } => {
            let nums = numbers(text);
            if !nums.is_empty() {
                let (s, e) = nums[nth.index(nums.len())];
                text.splice(s..e, format!("{with:?}").into_bytes());
            }
        }
        Mutation::SwapLines { a, b } => {
            let mut ls = lines(text);
            if !ls.is_empty() {
                let (a, b) = (a.index(ls.len()), b.index(ls.len()));
                ls.swap(a, b);
                *text = ls.concat();
            }
        }
        Mutation::Truncate { at } => text.truncate(at.index(n + 1)),
    }
}

proptest! {
    // About 0.1 ms a case in the test profile: 5000 cases take well under a second.
    #![proptest_config(ProptestConfig {
        cases: 5000,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("proptest-regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_spec_text_never_panics(mutations in prop::collection::vec(mutation(), 1..4)) {
        let mut text = BUNDLED_ARM.as_bytes().to_vec();
        for m in &mutations {
            apply(&mut text, m);
        }
        assert_sane(&String::from_utf8_lossy(&text));
    }

    #[test]
    fn overrides_never_panic(
        path in prop::collection::vec(
            prop_oneof![
                prop::sample::select(vec![
                    "segments", "muscles", "schedule", "joint", "mass_kg", "off_s", "on_s",
                    "mmax_nm", "name", "side", "SE", "WE", "forearm", "hand", "throw",
                    "end_time_s", "regularisation", "clamp_negative_sec_in_shortening",
                    "ball", "", " ", "=", "0", "1", "5", "6", "-1", "99999999999999999999",
                ]).prop_map(String::from),
                "[ -~]{0,6}",
            ],
            0..6,
        ),
        value in prop_oneof![
            prop::sample::select(NUMBERS.to_vec()).prop_map(String::from),
            any::<f64>().prop_map(|x| x.to_string()),
            "[ -~]{0,8}",
        ],
        equals in any::<bool>(),
    ) {
        let mut spec = parse_spec(BUNDLED_ARM, Path::new(FILE)).unwrap();
        let assignment = if equals {
            format!("{}={value}", path.join("."))
        } else {
            path.join(".")
        };
        match apply_override(&mut spec, &assignment) {
            Ok(()) => {
                // Whatever it set, check reports it or accepts it.
                let _ = check(&spec, Path::new(FILE));
            }
            Err(e) => prop_assert!(e.to_string().starts_with("--set "), "{e}"),
        }
    }
}

#[test]
fn every_single_byte_deletion() {
    let bytes = BUNDLED_ARM.as_bytes();
    let mut loaded = 0;
    for i in 0..bytes.len() {
        let mut text = bytes.to_vec();
        text.remove(i);
        loaded += usize::from(assert_sane(&String::from_utf8_lossy(&text)));
    }
    // Deleting a byte of a comment or of indentation changes nothing.
    assert!(loaded > bytes.len() / 3, "{loaded} of {}", bytes.len());
}

#[test]
fn every_truncation() {
    for end in (0..BUNDLED_ARM.len()).filter(|&i| BUNDLED_ARM.is_char_boundary(i)) {
        assert!(!assert_sane(&BUNDLED_ARM[..end]) || BUNDLED_ARM[end..].trim().is_empty());
    }
}

#[test]
fn number_finder() {
    assert_eq!(
        numbers(b"a: 0.5, b1: -2e-3, c: [1,2]"),
        vec![(3, 6), (12, 17), (23, 24), (25, 26)]
    );
}
