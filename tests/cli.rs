//! The `capflow` binary end to end: exit codes, one-line errors, output files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BASE: &str = r#"name = "t"
[capsule]
r2 = 0.5
Lambda = 0.2
[flow]
type = "planar"
xi = 2.0
[run]
t_end = 5.0
[theory]
t_transient = 20.0
t_average = 100.0
"#;

fn capflow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_capflow"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("capflow-tests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Each malformed file: exit code 2, a single stderr line naming the file, the key
/// and the reason, no panic.
#[test]
fn malformed_scenarios_fail_with_one_line() {
    let dir = tmp("bad");
    let cases: [(&str, String, &str, &str); 9] = [
        (
            "unknown.toml",
            BASE.replace("r2 = 0.5", "r2 = 0.5\nfoo = 1"),
            "capsule.foo",
            "unknown key",
        ),
        (
            "wrongtype.toml",
            BASE.replace("r2 = 0.5", "r2 = \"half\""),
            "capsule.r2",
            "invalid type",
        ),
        (
            "r2zero.toml",
            BASE.replace("r2 = 0.5", "r2 = 0.0"),
            "capsule.r2",
            "must lie in [0.001, 1000]",
        ),
        (
            "r2neg.toml",
            BASE.replace("r2 = 0.5", "r2 = -0.5"),
            "capsule.r2",
            "must lie in [0.001, 1000]",
        ),
        (
            "xineg.toml",
            BASE.replace("xi = 2.0", "xi = -1.0"),
            "flow.xi",
            ">= 0",
        ),
        (
            "both.toml",
            BASE.replace("Lambda = 0.2", "Lambda = 0.2\ncapillary = 0.1"),
            "capsule.Lambda",
            "exactly one",
        ),
        (
            "sweep.toml",
            format!("{BASE}[sweep]\n\"capsule.stiffness\" = [1, 2]\n"),
            "sweep.\"capsule.stiffness\"",
            "does not exist",
        ),
        ("empty.toml", String::new(), "empty.toml", "empty"),
        (
            "tag.toml",
            BASE.replace("\"planar\"", "\"vortex\""),
            "flow.type",
            "unknown plugin",
        ),
    ];
    let o = dir.join("o");
    for (name, text, key, reason) in cases {
        let f = write(&dir, name, &text);
        for cmd in ["check", "theory"] {
            let args: Vec<&str> = if cmd == "check" {
                vec!["check", f.to_str().unwrap()]
            } else {
                vec!["theory", f.to_str().unwrap(), "--out", o.to_str().unwrap()]
            };
            let out = capflow(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} ({cmd}): {err}");
            assert_eq!(
                err.trim_end().lines().count(),
                1,
                "{name}: one line, got {err:?}"
            );
            assert!(err.contains(name), "{name}: names the file: {err}");
            assert!(err.contains(key), "{name}: names the key {key}: {err}");
            assert!(err.contains(reason), "{name}: says {reason}: {err}");
            assert!(!err.contains("panicked"), "{name}: {err}");
        }
    }
    // A bad bending modulus: `check` and `run` name the key and the reason; `theory`
    // refuses any bending (the model has none), naming the key.
    let f = write(
        &dir,
        "kbneg.toml",
        &format!(
            "{}[simulation]\nr0_cells = 3\n",
            BASE.replace(
                "Lambda = 0.2",
                "Lambda = 0.2\nbending = { type = \"dihedral\", kb = -1.0 }"
            )
        ),
    );
    for args in [
        vec!["check", f.to_str().unwrap()],
        vec!["run", f.to_str().unwrap(), "--out", o.to_str().unwrap()],
        vec!["theory", f.to_str().unwrap(), "--out", o.to_str().unwrap()],
    ] {
        let out = capflow(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err:?}");
        let reason = if args[0] == "theory" {
            "no bending energy"
        } else {
            "capsule.bending.kb: must be positive"
        };
        assert!(err.contains(reason), "{args:?}: {err}");
    }
    // A theory-only restriction is still an input error (exit 2).
    let f = write(&dir, "sphere.toml", &BASE.replace("r2 = 0.5", "r2 = 1.0"));
    let out = capflow(&[
        "theory",
        f.to_str().unwrap(),
        "--out",
        dir.join("o").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("capsule.r2"));
    // Usage errors are exit code 2 too.
    assert_eq!(capflow(&["theory"]).status.code(), Some(2));
    assert_eq!(capflow(&["frobnicate"]).status.code(), Some(2));
    let out = capflow(&[
        "theory",
        f.to_str().unwrap(),
        "--out",
        "x",
        "--threads",
        "0",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn plugins_lists_and_documents() {
    let out = capflow(&["plugins"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.lines()
            .any(|l| l.starts_with("flow") && l.contains("planar")),
        "{text}"
    );
    let out = capflow(&["plugins", "planar"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("type = \"planar\""));
    assert_eq!(capflow(&["plugins", "nope"]).status.code(), Some(2));
}

#[test]
fn check_prints_the_derived_quantities() {
    let dir = tmp("check");
    let f = write(
        &dir,
        "c.toml",
        &BASE.replace("Lambda = 0.2", "capillary = 0.1"),
    );
    let out = capflow(&["check", f.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for what in [
        "g''",
        "z1",
        "h3",
        "Delta",
        "Lambda =",
        "capillary given",
        "E/(mu s R0) = 20",
    ] {
        assert!(text.contains(what), "check prints {what}: {text}");
    }
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn theory_single_case_writes_csv_json_png() {
    let dir = tmp("single");
    let f = write(&dir, "one.toml", BASE);
    let out_dir = dir.join("out");
    let out = capflow(&[
        "theory",
        f.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = read(&out_dir.join("theory.csv"));
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("T,theta,phi,R,D_xy"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 251, "T = 0 .. 5 every 0.02");
    assert_eq!(rows[0][0], 0.0);
    assert!(
        (rows[0][1] - std::f64::consts::FRAC_PI_4).abs() < 1e-15,
        "theta0 = pi/4"
    );
    // D_xy(0) is the stress-free shape's (a1 - a2)/(a1 + a2) = 1/3 for r2 = 0.5.
    assert!(
        (rows[0][4] - 1.0 / 3.0).abs() < 1e-12,
        "D_xy(0) = {}",
        rows[0][4]
    );
    let json: serde_json::Value =
        serde_json::from_str(&read(&out_dir.join("summary.json"))).unwrap();
    assert!(json["tumbling_rate"].is_number());
    assert!(["SW", "IM", "TU", "ST"].contains(&json["regime"].as_str().unwrap()));
    let png = std::fs::read(out_dir.join("theory.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn theory_sweep_is_thread_independent() {
    let dir = tmp("sweep");
    let text = format!("{BASE}[sweep]\n\"capsule.r2\" = [0.5, 0.8]\n\"flow.xi\" = {{ from = 1.0, to = 9.0, steps = 3 }}\n\"capsule.Lambda\" = [0.1, 0.6, 1.2]\n");
    let f = write(&dir, "s.toml", &text);
    let mut tables = Vec::new();
    for threads in ["1", "2"] {
        let o = dir.join(format!("out{threads}"));
        let out = capflow(&[
            "theory",
            f.to_str().unwrap(),
            "--out",
            o.to_str().unwrap(),
            "--threads",
            threads,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        tables.push(read(&o.join("phase_diagram.csv")));
        let png = std::fs::read(o.join("phase_diagram.png")).unwrap();
        assert_eq!(&png[..4], b"\x89PNG");
    }
    assert_eq!(
        tables[0], tables[1],
        "results do not depend on the thread count"
    );
    let mut lines = tables[0].lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("xi,Lambda,r2,r3,viscosity_ratio,tumbling_rate,regime"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 18);
    // first axis outermost, last fastest
    assert_eq!((rows[0][2], rows[0][0], rows[0][1]), ("0.5", "1", "0.1"));
    assert_eq!((rows[1][2], rows[1][0], rows[1][1]), ("0.5", "1", "0.6"));
    assert_eq!(rows[17][2], "0.8");
    // the soft capsule in shear swings, the stiff one tumbles (Fig. 5's corners)
    assert_eq!(rows[0][6], "SW");
    assert_eq!(rows[2][6], "TU");
}

#[test]
fn bench_commands_report_and_refuse() {
    let out = capflow(&[
        "bench",
        "lbm",
        "--n",
        "8",
        "--steps",
        "2",
        "--repeat",
        "3",
        "--threads",
        "1",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap();
    let value: f64 = last
        .strip_prefix("MLUPS ")
        .expect("last line is `MLUPS <median>`")
        .parse()
        .unwrap();
    assert!(value > 0.0);
    assert_eq!(
        text.lines()
            .filter(|l| l.trim_start().starts_with("repetition "))
            .count(),
        3
    );
    // by default no velocity field is stored, and the report says so; on request it is
    assert!(text.contains("velocity field not stored"), "{text}");
    let out = capflow(&[
        "bench",
        "lbm",
        "--n",
        "8",
        "--steps",
        "2",
        "--repeat",
        "1",
        "--threads",
        "1",
        "--velocity-field",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("velocity field stored every step"),
        "{text}"
    );
    let out = capflow(&[
        "bench",
        "lbm",
        "--n",
        "6",
        "--steps",
        "1",
        "--repeat",
        "1",
        "--precision",
        "f32",
    ]);
    assert!(out.status.success());
    let out = capflow(&["bench", "lbm", "--precision", "f16"]);
    assert_eq!(out.status.code(), Some(2));
    // the two-level lattice against the uniform one: the last line SPEEDUP; with
    // --no-uniform the two-level step alone, by part, and no SPEEDUP line
    let two_level = |extra: &[&str]| {
        let mut args = vec![
            "bench",
            "two-level",
            "--r0",
            "4",
            "--box",
            "4",
            "--fine-block",
            "2",
            "--steps",
            "2",
            "--warmup",
            "2",
            "--repeat",
            "1",
            "--threads",
            "1",
        ];
        args.extend(extra);
        let out = capflow(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let both = two_level(&[]);
    let speedup: f64 = both
        .lines()
        .last()
        .and_then(|l| l.strip_prefix("SPEEDUP "))
        .expect("last line is `SPEEDUP <ratio>`")
        .parse()
        .unwrap();
    assert!(
        speedup > 0.0 && both.contains("uniform fine  16^3"),
        "{both}"
    );
    let alone = two_level(&["--no-uniform"]);
    assert!(
        !alone.contains("SPEEDUP")
            && !alone.contains("uniform fine")
            && alone.contains("not timed (--no-uniform)")
            && alone.contains("restriction")
            && alone.contains("velocities stored nowhere"),
        "{alone}"
    );
    let stored = two_level(&["--no-uniform", "--velocity-field"]);
    assert!(
        stored.contains("velocities stored at every site"),
        "{stored}"
    );
    let out = capflow(&[
        "bench",
        "membrane",
        "--n",
        "2",
        "--evaluations",
        "2",
        "--repeat",
        "1",
        "--law",
        "skalak",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("128 elements, 66 nodes"));
    assert_eq!(
        capflow(&["bench", "membrane", "--law", "rubber"])
            .status
            .code(),
        Some(2)
    );
    // inline specs with parameters, and a bending model beside the law
    let small = [
        "bench",
        "membrane",
        "--n",
        "2",
        "--evaluations",
        "2",
        "--repeat",
        "1",
    ];
    let mut args = small.to_vec();
    args.extend([
        "--fluid-n",
        "0",
        "--law",
        "{ type = \"skalak\", C = 3.0 }",
        "--bending",
        "{ type = \"dihedral\", kb = 0.01 }",
    ]);
    let out = capflow(&args);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("bending dihedral") && text.contains("bending_ms"),
        "{text}"
    );
    for (option, bad, says) in [
        (
            "--law",
            "{ type = \"skalak\", D = 3.0 }",
            "unknown field `D`",
        ),
        ("--bending", "{ type = \"dihedral\" }", "missing field `kb`"),
        (
            "--bending",
            "skalak",
            "unknown variant `skalak`, expected `dihedral`",
        ),
        ("--law", "{ type = skalak", "not an inline TOML table"),
    ] {
        let mut args = small.to_vec();
        args.extend(["--fluid-n", "0", option, bad]);
        let out = capflow(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{option} {bad}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err:?}");
        assert!(err.contains(says), "{option} {bad}: {err}");
    }
    // the coupled step by stage: five stages, shares that add up, the last line the
    // share outside the fluid step; too few steps in the run and a sweep are refused
    let out = capflow(&[
        "bench",
        "coupled",
        "scenarios/demo.toml",
        "--steps",
        "3",
        "--warmup",
        "1",
        "--repeat",
        "1",
        "--threads",
        "1",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let shares: Vec<f64> = text
        .lines()
        .filter(|l| l.contains("ms per step") && l.trim_end().ends_with('%'))
        .map(|l| l.split_whitespace().nth_back(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(shares.len(), 5, "{text}");
    assert!((shares.iter().sum::<f64>() - 100.0).abs() < 0.5, "{text}");
    let last = text.lines().last().unwrap();
    let share: f64 = last
        .strip_prefix("MEMBRANE_COUPLING_SHARE ")
        .expect("last line is the share")
        .parse()
        .unwrap();
    assert!((share - (100.0 - shares[3])).abs() < 0.2, "{text}");
    for args in [
        &[
            "bench",
            "coupled",
            "scenarios/demo.toml",
            "--steps",
            "100000",
        ][..],
        &["bench", "coupled", "scenarios/paper/fig5_r4.toml"][..],
    ] {
        let out = capflow(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1);
    }
}

/// The malformed-input corpus (tests/bad/, one file per mistake: syntax errors, wrong
/// types, out-of-range and non-finite values, contradictory or missing keys, unknown
/// keys and plugin tags, impossible set-ups, sweeps that expand to nothing or to too
/// many cases, a deeply nested file, an empty file). Each file's first line says
/// `# expect: KEY | REASON` and its second `# commands: ...`: every command named
/// exits with code 2 and one stderr line naming the file; `check` and `run` name the
/// key and the reason, `theory` the key's first part (it may refuse the file for its
/// own reason, e.g. bending). No panic, no allocation abort.
#[test]
fn the_malformed_corpus_fails_with_one_line_each() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad");
    let out = tmp("corpus");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&corpus)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 40, "the corpus has {} files", files.len());
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(f).unwrap();
        let (key, reason, commands) = if text.is_empty() {
            ("", "the file is empty", "check theory run")
        } else {
            let mut l = text.lines();
            let expect = l
                .next()
                .and_then(|x| x.strip_prefix("# expect: "))
                .expect("# expect line");
            let commands = l
                .next()
                .and_then(|x| x.strip_prefix("# commands: "))
                .expect("# commands line");
            let (k, r) = expect.split_once(" | ").expect("KEY | REASON");
            (k.trim(), r.trim(), commands)
        };
        for cmd in commands.split_whitespace() {
            let o = out.join(format!("{name}.{cmd}"));
            let args: Vec<&str> = match cmd {
                "check" => vec!["check", f.to_str().unwrap()],
                other => vec![other, f.to_str().unwrap(), "--out", o.to_str().unwrap()],
            };
            let r = capflow(&args);
            let err = String::from_utf8_lossy(&r.stderr);
            assert_eq!(r.status.code(), Some(2), "{name} ({cmd}): {err}");
            assert_eq!(err.trim_end().lines().count(), 1, "{name} ({cmd}): {err:?}");
            assert!(err.contains(&name), "{name} ({cmd}): names the file: {err}");
            if cmd == "theory" {
                let top = key.split('.').next().unwrap_or("");
                assert!(err.contains(top), "{name} (theory): names {top}: {err}");
            } else {
                assert!(
                    err.contains(key) && err.contains(reason),
                    "{name} ({cmd}): {key} | {reason}: {err}"
                );
            }
        }
    }
}

/// `--set PATH=VALUE` changes a key of the file for `check`, `theory` and `run`: the
/// changed scenario is what runs (the theory's Xi, the lattice's R0), is kept as
/// DIR/input.toml beside the outputs, and a bad setting or an unknown key is one line
/// with exit code 2; `--set` with `--resume` is a usage error.
#[test]
fn settings_from_the_command_line_change_the_scenario() {
    let dir = tmp("set");
    let file = write(&dir, "t.toml", BASE);
    let file_s = file.to_str().unwrap();
    let o = capflow(&["check", file_s, "--set", "flow.xi=4.5"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && out.contains("Xi = 4.5"), "{out}");
    let th = dir.join("theory");
    let o = capflow(&[
        "theory",
        file_s,
        "--out",
        th.to_str().unwrap(),
        "--set",
        "flow.xi=4.5",
        "--set",
        "theory.t_average=50",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let input = read(&th.join("input.toml"));
    assert!(
        input.starts_with("# ") && input.contains("--set flow.xi=4.5"),
        "{input}"
    );
    assert!(read(&th.join("scenario.toml")).contains("xi = 4.5"));
    for (args, says) in [
        (vec!["--set", "flow.xii=3"], "did you mean `xi`"),
        (vec!["--set", "flow.xi"], "PATH=VALUE"),
        (vec!["--set", "capsule.r2=[0.5"], "is not TOML"),
    ] {
        let mut a = vec!["check", file_s];
        a.extend(args.iter().copied());
        let o = capflow(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let o = capflow(&[
        "run",
        "--resume",
        th.to_str().unwrap(),
        "--set",
        "flow.xi=1",
    ]);
    assert_eq!(o.status.code(), Some(2));
}
