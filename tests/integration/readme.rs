//! The README's first run: its block exists, every `cargo xtask` line in it is a
//! command the front door accepts, the files it names are in the repository, and every
//! build the README prints is a release build. `.ci/walkthrough` runs the block itself
//! (release CI); this test keeps it from drifting between runs of that script.
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn readme() -> String {
    std::fs::read_to_string(repo().join("README.md")).expect("README.md")
}

/// The sh block of the section, as `.ci/walkthrough` extracts it.
fn first_run_block(text: &str) -> Vec<String> {
    let section = text
        .split("\n## ")
        .find(|s| s.starts_with("First run, from a fresh clone"))
        .expect("README.md has a section `## First run, from a fresh clone`");
    let start = section
        .find("```sh\n")
        .expect("the section has a ```sh block")
        + 6;
    let end = section[start..].find("\n```").expect("the block is closed") + start;
    section[start..end].lines().map(str::to_string).collect()
}

#[test]
fn readme_first_run_commands_parse_and_name_existing_files() {
    let block = first_run_block(&readme());
    let mut xtask_lines = 0;
    for line in block.iter().filter(|l| !l.trim_start().starts_with('#')) {
        let code = line.split(" # ").next().unwrap_or(line).trim();
        if let Some(args) = code.strip_prefix("cargo xtask ") {
            xtask_lines += 1;
            let words: Vec<&str> = args.split_whitespace().collect();
            <xtask::Cli as clap::Parser>::try_parse_from(
                std::iter::once("cargo xtask").chain(words.iter().copied()),
            )
            .unwrap_or_else(|e| panic!("README first run: `{code}` does not parse: {e}"));
        }
        if code.starts_with("cargo build") || code.starts_with("cargo run") {
            assert!(
                code.contains("--release"),
                "README first run: `{code}` is not a release build"
            );
        }
        for w in code.split_whitespace() {
            if w.starts_with("assets/") || w.starts_with("crates/") {
                assert!(
                    repo().join(w).exists(),
                    "README first run: `{w}` does not exist"
                );
            }
        }
    }
    assert!(
        xtask_lines >= 5,
        "the first run has its commands ({xtask_lines})"
    );
    let script = repo().join(".ci/walkthrough");
    let text = std::fs::read_to_string(&script).expect(".ci/walkthrough");
    assert!(text.contains("## First run, from a fresh clone"));
}

#[test]
fn readme_builds_are_release_builds() {
    // every line of a fenced block and every inline code span (line breaks joined)
    // that builds, runs or tests with cargo (`cargo xtask` is a release alias)
    let text = readme();
    let mut code: Vec<String> = Vec::new();
    let mut prose = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if fenced {
            code.push(line.to_string());
        } else {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    code.extend(
        prose
            .split('`')
            .skip(1)
            .step_by(2)
            .map(|s| s.split_whitespace().collect::<Vec<_>>().join(" ")),
    );
    let mut builds = 0;
    for s in code {
        for verb in ["cargo build", "cargo run", "cargo test"] {
            if let Some(i) = s.find(verb) {
                builds += 1;
                let rest = &s[i..];
                let cmd = rest
                    .split(['#', ';', '|', '>', '(', ')'])
                    .next()
                    .unwrap_or(rest);
                assert!(
                    cmd.contains("--release"),
                    "README: `{cmd}` is not a release build"
                );
            }
        }
    }
    assert!(builds >= 4, "README's builds found ({builds})");
}
