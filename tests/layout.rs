//! The house reads one way (docs/design.md): no file imports another that imports it back,
//! directly or through others, and no stage of the data flow imports a later one, as
//! `scripts/imports.py` finds them.

use std::path::Path;
use std::process::Command;

/// `scripts/imports.py --json` over `src`: its exit status and findings.
fn imports(src: &Path) -> (bool, serde_json::Value) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/imports.py");
    let out = Command::new("python3")
        .arg(script)
        .arg("--src")
        .arg(src)
        .arg("--json")
        .output()
        .expect("python3 runs scripts/imports.py");
    let found = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out.status.success(), found)
}

#[test]
fn no_file_imports_in_a_circle_or_against_the_data_flow() {
    let (ok, found) = imports(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    assert!(ok, "{found:#}");
}

#[test]
fn the_checker_finds_a_circle_and_an_import_against_the_flow() {
    // Two files of one stage that take each other's items, and memory taking nav's.
    let dir = std::env::temp_dir().join(format!("glam-layout-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("nav")).unwrap();
    let write = |path: &str, text: &str| std::fs::write(src.join(path), text).unwrap();
    write("lib.rs", "pub mod memory;\npub mod nav;\n");
    write("memory.rs", "use crate::nav::Step;\npub struct Voxel;\n");
    write("nav/mod.rs", "mod a;\nmod b;\npub use a::Step;\n");
    write("nav/a.rs", "use super::b::Plan;\npub struct Step(Plan);\n");
    write(
        "nav/b.rs",
        "// A comment naming super::a::Step is no import.\npub struct Plan(super::a::Step);\n",
    );
    let (ok, found) = imports(&src);
    assert!(!ok);
    assert_eq!(
        found["circles"],
        serde_json::json!([["src/nav/a.rs", "src/nav/b.rs"]])
    );
    assert_eq!(
        found["backwards"],
        serde_json::json!([["src/memory.rs", "src/nav/a.rs"]])
    );
    std::fs::remove_dir_all(dir).unwrap();
}
