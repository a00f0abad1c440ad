use std::path::Path;

use serde::Deserialize;

use super::*;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Inner {
    density: f64,
    method: Option<Method>,
    blocks: Option<Vec<Block>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Block {
    min: Vec<f64>,
    max: Vec<f64>,
}

#[derive(Debug, Deserialize, PartialEq)]
#[serde(rename_all = "kebab-case")]
enum Method {
    Summation,
    Continuity,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct Top {
    name: String,
    end_time: f64,
    steps: Option<u32>,
    fluid: Inner,
}

fn load_str(text: &str, ov: &[&str]) -> Result<Loaded<Top>, CaseError> {
    let ov: Vec<String> = ov.iter().map(|s| s.to_string()).collect();
    from_str(text, Path::new("case.toml"), &ov)
}

#[test]
fn good_case_reads() {
    let l = load_str(
        "name = 'a'\nend_time = 1\n[fluid]\ndensity = 1000.0\nmethod = 'continuity'\n",
        &[],
    )
    .unwrap();
    assert!(l.checker.is_empty());
    assert_eq!(l.case.end_time, 1.0);
    assert_eq!(l.case.fluid.method, Some(Method::Continuity));
    assert!(l.case.steps.is_none());
}

#[test]
fn all_errors_at_once_with_lines() {
    let text = "name = 'a'\nend_tme = 1.0\nsteps = -3\n[fluid]\ndensity = 'heavy'\nmethod = 'sumation'\n[[fluid.blocks]]\nmin = [0, 0]\nmaxx = [1, 1]\n";
    let l = load_str(text, &[]).unwrap();
    let err = l.checker.finish().unwrap_err();
    let msg = err.to_string();
    // unknown key with hint, at its line
    assert!(
        msg.contains("case.toml:2:1: key `end_tme`: unknown key; did you mean `end_time`?"),
        "{msg}"
    );
    // the missing required key, reported at its table (the root)
    assert!(msg.contains("key `end_time`: missing key"), "{msg}");
    assert!(
        msg.contains("case.toml:3:9: key `steps`: must be zero or positive"),
        "{msg}"
    );
    assert!(
        msg.contains("case.toml:5:11: key `fluid.density`: expected a number, found a string"),
        "{msg}"
    );
    assert!(
        msg.contains("key `fluid.method`: unknown choice \"sumation\""),
        "{msg}"
    );
    assert!(msg.contains("did you mean \"summation\""), "{msg}");
    assert!(
        msg.contains("key `fluid.blocks[0].maxx`: unknown key; did you mean `max`?"),
        "{msg}"
    );
    assert!(
        msg.contains("key `fluid.blocks[0].max`: missing key"),
        "{msg}"
    );
    assert_eq!(err.diagnostics.len(), 7, "{msg}");
}

#[test]
fn overrides_replace_and_are_located() {
    let text = "name = 'a'\nend_time = 1.0\n[fluid]\ndensity = 1000.0\n[[fluid.blocks]]\nmin = [0, 0]\nmax = [1, 1]\n";
    let l = load_str(
        text,
        &[
            "fluid.density=998.2",
            "fluid.blocks[0].max=[2.0, 3.0]",
            "end_time=\"x\"",
        ],
    )
    .unwrap();
    assert_eq!(l.case.fluid.density, 998.2);
    assert_eq!(l.case.fluid.blocks.as_ref().unwrap()[0].max, vec![2.0, 3.0]);
    let msg = l.checker.finish().unwrap_err().to_string();
    assert!(
        msg.contains("--set end_time=\"x\": key `end_time`: expected a number"),
        "{msg}"
    );
}

#[test]
fn syntax_error_is_located() {
    let err = load_str("name = 'a'\nend_time = = 1\n", &[]).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("case.toml:2:"), "{msg}");
    assert!(msg.contains("not valid TOML"), "{msg}");
}

#[test]
fn checker_locates_physical_errors() {
    let text = "name = 'a'\nend_time = -1.0\n[fluid]\ndensity = 0.0\n";
    let mut l = load_str(text, &[]).unwrap();
    l.checker.positive("end_time", l.case.end_time, "s");
    l.checker
        .positive("fluid.density", l.case.fluid.density, "kg/m^3");
    let msg = l.checker.finish().unwrap_err().to_string();
    assert!(
        msg.contains("case.toml:2:1: key `end_time`: must be a positive number (in s), got -1"),
        "{msg}"
    );
    assert!(
        msg.contains("case.toml:4:1: key `fluid.density`: must be a positive number"),
        "{msg}"
    );
}

#[test]
fn out_of_range_integer_is_located_and_reading_goes_on() {
    let text = "name = 'a'\nend_time = 1.0\nsteps = 5000000000\n[fluid]\ndensity = 'x'\n";
    let l = load_str(text, &[]).unwrap();
    let msg = l.checker.finish().unwrap_err().to_string();
    assert!(
        msg.contains("case.toml:3:9: key `steps`: 5000000000 is out of range (at most 4294967295)"),
        "{msg}"
    );
    // the keys after it are still read
    assert!(
        msg.contains("key `fluid.density`: expected a number"),
        "{msg}"
    );
}
