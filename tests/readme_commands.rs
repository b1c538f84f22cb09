//! The README's commands work as written, as far as a test can tell without flying: every
//! `dynsoar` and `dynsoar-sitl` command line in it (fenced blocks and inline code) names
//! subcommands and flags that the binaries' `--help` lists, every repository file it names
//! exists, and every relative link points to a file in the repository.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn readme() -> String {
    std::fs::read_to_string(repo().join("README.md")).unwrap()
}

fn bin(name: &str) -> PathBuf {
    let dynsoar = PathBuf::from(env!("CARGO_BIN_EXE_dynsoar"));
    if name == "dynsoar" {
        dynsoar
    } else {
        // `cargo test --workspace` builds the SITL binary beside `dynsoar`.
        dynsoar.with_file_name(name)
    }
}

/// Shell-like words: whitespace-separated, single or double quotes group, `#` starts a comment.
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quote: Option<char> = None;
    let mut in_word = false;
    for c in line.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => cur.push(c),
            None if c == '\'' || c == '"' => {
                quote = Some(c);
                in_word = true;
            }
            None if c == '#' && !in_word => break,
            None if c.is_whitespace() => {
                if in_word {
                    out.push(std::mem::take(&mut cur));
                    in_word = false;
                }
            }
            None => {
                cur.push(c);
                in_word = true;
            }
        }
    }
    if in_word {
        out.push(cur);
    }
    out
}

/// Every command line of the README: lines of fenced blocks, and inline code spans, split at
/// `&&`, `;` and `|`.
fn command_lines(text: &str) -> Vec<Vec<String>> {
    let mut raw = Vec::new();
    let mut fenced = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            raw.push(t.to_string());
        } else {
            // Inline code spans.
            let parts: Vec<&str> = line.split('`').collect();
            for (i, p) in parts.iter().enumerate() {
                if i % 2 == 1 {
                    raw.push(p.to_string());
                }
            }
        }
    }
    let mut out = Vec::new();
    for r in raw {
        let w = words(&r);
        for cmd in w.split(|x| x == "&&" || x == ";" || x == "|" || x == "&") {
            if !cmd.is_empty() {
                out.push(cmd.to_vec());
            }
        }
    }
    out
}

/// `--help` of a command path, cached.
struct Help {
    cache: std::collections::HashMap<Vec<String>, String>,
}

impl Help {
    fn get(&mut self, prog: &str, path: &[String]) -> &str {
        let mut key = vec![prog.to_string()];
        key.extend(path.iter().cloned());
        self.cache.entry(key).or_insert_with(|| {
            let out = Command::new(bin(prog))
                .args(path)
                .arg("--help")
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "`{prog} {} --help` failed: {}",
                path.join(" "),
                String::from_utf8_lossy(&out.stderr)
            );
            String::from_utf8(out.stdout).unwrap()
        })
    }
}

/// Subcommand names listed under `Commands:`.
fn subcommands(help: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut inside = false;
    for line in help.lines() {
        if line.starts_with("Commands:") {
            inside = true;
            continue;
        }
        if inside {
            if !line.starts_with("  ") {
                inside = false;
                continue;
            }
            if let Some(name) = line.split_whitespace().next() {
                out.insert(name.to_string());
            }
        }
    }
    out
}

/// Flags (`--long` and `-s`) the help lists in its option lines.
fn flags(help: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in help.lines() {
        let t = line.trim_start();
        if !t.starts_with('-') {
            continue;
        }
        for w in t.split(|c: char| c.is_whitespace() || c == ',') {
            let name: String = w
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            if name.len() > 1 && name.starts_with('-') && name != "--" {
                out.insert(name);
            }
        }
    }
    out
}

fn program(word: &str) -> Option<&'static str> {
    match word.rsplit('/').next() {
        Some("dynsoar") => Some("dynsoar"),
        Some("dynsoar-sitl") => Some("dynsoar-sitl"),
        _ => None,
    }
}

/// One command line: `(program, arguments)` for the binaries, following `cargo run --release
/// [-p dynsoar-sitl] --` too.
fn invocation(cmd: &[String]) -> Option<(&'static str, Vec<String>)> {
    let first = cmd.first()?;
    if let Some(p) = program(first) {
        // Only the binaries as the README runs them, not prose such as "dynsoar's".
        if first == "dynsoar" || first == "dynsoar-sitl" || first.starts_with("target/release/") {
            return Some((p, cmd[1..].to_vec()));
        }
    }
    if first == "cargo" && cmd.get(1).map(String::as_str) == Some("run") {
        let sep = cmd.iter().position(|w| w == "--")?;
        let sitl = cmd[..sep]
            .windows(2)
            .any(|w| w[0] == "-p" && w[1] == "dynsoar-sitl");
        let p = if sitl { "dynsoar-sitl" } else { "dynsoar" };
        return Some((p, cmd[sep + 1..].to_vec()));
    }
    None
}

#[test]
fn every_command_and_flag_in_the_readme_exists() {
    let text = readme();
    let mut help = Help {
        cache: Default::default(),
    };
    let mut checked = 0;
    let mut errors = Vec::new();
    for cmd in command_lines(&text) {
        let Some((prog, args)) = invocation(&cmd) else {
            continue;
        };
        // Walk the subcommands, then check every flag against the deepest help.
        let mut path: Vec<String> = Vec::new();
        let mut rest = args.as_slice();
        while let Some(w) = rest.first() {
            if w.starts_with('-') {
                break;
            }
            let subs = subcommands(help.get(prog, &path));
            if subs.contains(w.as_str()) {
                path.push(w.clone());
                rest = &rest[1..];
            } else {
                if !subs.is_empty() {
                    errors.push(format!(
                        "`{}`: `{prog} {}` has no subcommand `{w}`",
                        cmd.join(" "),
                        path.join(" ")
                    ));
                }
                break;
            }
        }
        let known = flags(help.get(prog, &path));
        for w in rest {
            if w == "--" {
                break;
            }
            let negative_number = w.chars().nth(1).is_some_and(|c| c.is_ascii_digit());
            if w.starts_with('-') && w.len() > 1 && !negative_number {
                let name = w.split('=').next().unwrap_or(w);
                if !known.contains(name) {
                    errors.push(format!(
                        "`{}`: `{prog} {}` has no flag `{name}`",
                        cmd.join(" "),
                        path.join(" ")
                    ));
                }
            }
        }
        checked += 1;
    }
    println!("{checked} command lines checked");
    assert!(
        checked >= 10,
        "only {checked} command lines found in the README"
    );
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

/// Repository paths in the README's commands and links exist.
#[test]
fn every_file_and_link_in_the_readme_exists() {
    let text = readme();
    let root = repo();
    let mut missing = Vec::new();
    let roots = [
        "params/", "tools/", "docs/", "tests/", "src/", "sitl/", ".ci/",
    ];
    let mut check = |p: &str, what: &str| {
        let p = p.trim_end_matches(['.', ',', ':', ')']);
        if p.contains('*') || p.contains('<') || p.contains("..") {
            // A glob or a placeholder: its fixed directory must exist.
            let dir: String = p.split('*').next().unwrap_or("").to_string();
            let dir = Path::new(&dir);
            let dir = if dir.as_os_str().is_empty() || dir.to_string_lossy().ends_with('/') {
                dir.to_path_buf()
            } else {
                dir.parent().map(Path::to_path_buf).unwrap_or_default()
            };
            if !root.join(&dir).is_dir() {
                missing.push(format!("{what} {p}"));
            }
        } else if !root.join(p).exists() {
            missing.push(format!("{what} {p}"));
        }
    };
    for cmd in command_lines(&text) {
        for w in &cmd {
            let w = w.split('=').next_back().unwrap_or(w);
            if roots.iter().any(|r| w.starts_with(r)) {
                check(w, "file");
            }
        }
    }
    // Markdown links `](target)` that are not URLs or anchors.
    for part in text.split("](").skip(1) {
        let target = part.split(')').next().unwrap_or("");
        if target.starts_with("http") || target.starts_with('#') || target.is_empty() {
            continue;
        }
        check(target.split('#').next().unwrap_or(target), "link");
    }
    assert!(
        missing.is_empty(),
        "missing in the repository:\n{}",
        missing.join("\n")
    );
}

#[test]
fn the_parsers_see_what_they_should() {
    assert_eq!(
        words("a 'b c' \"d\" # e"),
        vec!["a".to_string(), "b c".to_string(), "d".to_string()]
    );
    let f = flags("  -o, --out <OUT>  Output\n      --json  JSON\n");
    assert!(f.contains("-o") && f.contains("--out") && f.contains("--json"));
    let s = subcommands("Commands:\n  sun  Sun\n  log  Logs\n\nOptions:\n  -h\n");
    assert_eq!(s.len(), 2);
    let lines = command_lines(
        "```sh\ntarget/release/dynsoar demo && x --y\n```\nsee `dynsoar sun --lat 1`",
    );
    assert_eq!(lines.len(), 3);
    assert_eq!(invocation(&lines[0]).unwrap().1, vec!["demo".to_string()]);
    assert!(invocation(&lines[1]).is_none());
    assert_eq!(invocation(&lines[2]).unwrap().0, "dynsoar");
}
