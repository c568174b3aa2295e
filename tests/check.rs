//! End to end: `ocp check` on every model file and on bad input.

mod common;
use common::ocp;

#[test]
fn every_model_checks() {
    let mut n = 0;
    let dirs = ["/models", "/models/replan"];
    let entries = dirs
        .iter()
        .flat_map(|d| std::fs::read_dir(format!("{}{d}", env!("CARGO_MANIFEST_DIR"))).unwrap());
    for e in entries {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "ocp") {
            let (code, out, err) = ocp(&["check", p.to_str().unwrap()]);
            assert_eq!(code, 0, "{}: {err}", p.display());
            assert!(out.starts_with("problem "), "{out}");
            n += 1;
        }
    }
    assert!(n >= 3);
}

#[test]
fn auv_summary_has_the_reference_sizes() {
    let (code, out, _) = ocp(&["check", "models/auv.ocp"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("states (6): px [m], py [m], psi [rad], vx [m/s], vy [m/s], rz [rad/s]"),
        "{out}"
    );
    assert!(
        out.contains("controls (3): Tu [N], Tv [N], Tr [N*m]"),
        "{out}"
    );
    assert!(out.contains("statics (1): tf [s]"), "{out}");
    assert!(
        out.contains("path constraints (16): clear[1,1], clear[1,2]"),
        "{out}"
    );
    assert!(out.contains("clear[4,4]"), "{out}");
    assert!(out.contains("objective: minimize tf"), "{out}");
}

#[test]
fn errors_exit_1_with_located_diagnostics() {
    let dir = std::env::temp_dir().join(format!("ocp-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.ocp");
    std::fs::write(&bad, "time t in [0, 1];\nstates { x; }\ncontrols { u; }\ndynamics { der(x) = u + zz; }\nminimize integral(u^2);\n").unwrap();
    let (code, _, err) = ocp(&["check", bad.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("error[E001]: unknown name 'zz'"), "{err}");
    assert!(err.contains("bad.ocp:4:25"), "{err}");
    // warnings alone pass, unless denied
    let warn = dir.join("warn.ocp");
    std::fs::write(&warn, "time t in [0, 1];\nstates { x; }\ncontrols { u; }\ndynamics { der(x) = abs(u); }\nminimize integral(u^2);\n").unwrap();
    assert_eq!(ocp(&["check", warn.to_str().unwrap()]).0, 0);
    assert_eq!(
        ocp(&["check", warn.to_str().unwrap(), "--deny-warnings"]).0,
        1
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_command_lines_exit_2() {
    let (code, _, err) = ocp(&["check", "no/such/file.ocp"]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot read no/such/file.ocp"), "{err}");
    assert_eq!(ocp(&["frobnicate"]).0, 2);
    let (code, _, err) = ocp(&["check", "models/auv.ocp", "--set", "l1"]);
    assert_eq!(code, 2);
    assert!(err.contains("--set takes name=value"), "{err}");
    let (code, _, err) = ocp(&["check", "models/auv.ocp", "--set", "l1=2"]);
    assert_eq!(code, 1);
    assert!(err.contains("E097"), "{err}");
    // a name the model does not have: the error says it came from --set and
    // what can be set (the AUV declares constants only)
    let (code, _, err) = ocp(&["check", "models/auv.ocp", "--set", "l3=2"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("cannot override 'l3' (--set)") && err.contains("the model has no parameters"),
        "{err}"
    );
}
