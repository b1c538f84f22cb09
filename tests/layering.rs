//! The direction of dependencies: physics <- optim <- config/mission <- runtime <- cli. The
//! physics and the optimiser take plain structs; nothing under `src/physics` or `src/optim`
//! names the layers above them.
#![allow(clippy::unwrap_used)]

use std::path::Path;

const UPPER: [&str; 4] = ["config", "mission", "runtime", "cli"];

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn physics_and_optim_do_not_name_the_layers_above_them() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut found = Vec::new();
    for lower in ["physics", "optim"] {
        let mut files = Vec::new();
        sources(&root.join(lower), &mut files);
        assert!(!files.is_empty(), "no sources under src/{lower}");
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for (n, line) in text.lines().enumerate() {
                let code = line.split("//").next().unwrap_or("");
                for up in UPPER {
                    let paths = [
                        format!("crate::{up}"),
                        format!("dynsoar::{up}"),
                        format!("super::super::{up}"),
                    ];
                    if paths.iter().any(|p| code.contains(p.as_str())) {
                        found.push(format!("{}:{}: {}", f.display(), n + 1, line.trim()));
                    }
                }
            }
        }
    }
    assert!(found.is_empty(), "upward references:\n{}", found.join("\n"));
}
