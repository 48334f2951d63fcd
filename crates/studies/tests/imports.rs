//! The crate's import graph, read from its sources: a study imports the kit and never
//! another study, the kit imports no study (nor the pipeline), and no two modules
//! import each other (directly or round a longer circle). A module and the modules
//! inside it (a study's parts) count as one.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Studies whose imports of other studies are still being removed: each name here
/// must really import another study (the test says when one no longer does).
const STILL_IMPORTING: &[&str] = &[];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a source file (`study/range/mod.rs` → `study::range`).
fn module_of(file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src()).unwrap().with_extension("");
    let mut m: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if m.last().is_some_and(|l| l == "mod" || l == "lib") {
        m.pop();
    }
    m
}

/// The code of a file: comments removed, and the test module at its end.
fn code(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        if line.trim() == "#[cfg(test)]" {
            break;
        }
        out.push_str(line.split("//").next().unwrap());
        out.push('\n');
    }
    out
}

/// Every path of the code that starts at `crate`, `super` or `self`, or at a child
/// module of `module`, as an absolute module path (`use` trees expanded).
fn paths(code: &str, module: &[String], children: &BTreeSet<Vec<String>>) -> Vec<Vec<String>> {
    let b = code.as_bytes();
    let is_id = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if is_id(b[i]) && (i == 0 || !(is_id(b[i - 1]) || b[i - 1] == b':')) {
            let mut j = i;
            while j < b.len() && is_id(b[j]) {
                j += 1;
            }
            let first = &code[i..j];
            if code[j..].starts_with("::") {
                let mut base: Vec<String> = match first {
                    "crate" => Vec::new(),
                    "self" => module.to_vec(),
                    "super" => module[..module.len().saturating_sub(1)].to_vec(),
                    m => {
                        let mut c = module.to_vec();
                        c.push(m.to_string());
                        if !children.contains(&c) {
                            i = j;
                            continue;
                        }
                        c
                    }
                };
                let mut k = j;
                tree(code, &mut k, &mut base, &mut out);
                i = k;
                continue;
            }
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Reads `::a::b`, `::{x, y::z}` … at `*k`, pushing the paths under `base`.
fn tree(code: &str, k: &mut usize, base: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    let b = code.as_bytes();
    let is_id = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let depth = base.len();
    while code[*k..].starts_with("::") {
        *k += 2;
        if b.get(*k) == Some(&b'{') {
            *k += 1;
            loop {
                while b
                    .get(*k)
                    .is_some_and(|c| c.is_ascii_whitespace() || *c == b',')
                {
                    *k += 1;
                }
                if b.get(*k).is_none_or(|&c| c == b'}') {
                    *k += 1;
                    break;
                }
                let s = *k;
                while b.get(*k).is_some_and(|&c| is_id(c)) {
                    *k += 1;
                }
                let mut sub = base.clone();
                match &code[s..*k] {
                    "super" => {
                        sub.pop();
                    }
                    "self" | "" => {}
                    id => sub.push(id.to_string()),
                }
                if code[*k..].starts_with("::") {
                    tree(code, k, &mut sub, out);
                } else {
                    out.push(sub);
                }
                // skip `as name` and anything up to the next item
                while b.get(*k).is_some_and(|&c| c != b',' && c != b'}') {
                    *k += 1;
                }
            }
            base.truncate(depth);
            return;
        }
        let s = *k;
        while b.get(*k).is_some_and(|&c| is_id(c)) {
            *k += 1;
        }
        match &code[s..*k] {
            "super" => {
                base.pop();
            }
            "self" => {}
            id => base.push(id.to_string()),
        }
    }
    out.push(base.clone());
}

/// The longest module that `path` starts with.
fn resolve(path: &[String], modules: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    (1..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|p| modules.contains(p))
}

struct Graph {
    /// module → the modules its code names
    edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
    /// the crate root's re-exports of modules (`pub use study::x::y as z`): name →
    /// the module
    aliases: BTreeMap<String, Vec<String>>,
}

fn graph() -> Graph {
    let mut files = Vec::new();
    rs_files(&src(), &mut files);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(f)).collect();
    let children_of = |m: &[String]| -> BTreeSet<Vec<String>> {
        modules
            .iter()
            .filter(|c| c.len() == m.len() + 1 && c.starts_with(m))
            .cloned()
            .collect()
    };
    // the root's re-exports of modules, under their own names or others
    let lib = code(&std::fs::read_to_string(src().join("lib.rs")).unwrap());
    let mut aliases = BTreeMap::new();
    for stmt in lib.split(';') {
        let Some(st) = stmt.find("pub use ") else {
            continue;
        };
        let stmt = &stmt[st + 4..];
        for p in paths(stmt, &[], &children_of(&[])) {
            if modules.contains(&p) {
                let name = match stmt.find(" as ") {
                    Some(a) => stmt[a + 4..].trim().to_string(),
                    None => p.last().unwrap().clone(),
                };
                aliases.insert(name, p);
            }
        }
    }
    let mut edges = BTreeMap::new();
    for f in &files {
        let m = module_of(f);
        let text = code(&std::fs::read_to_string(f).unwrap());
        let to: BTreeSet<Vec<String>> = paths(&text, &m, &children_of(&m))
            .into_iter()
            .map(|p| match p.first().and_then(|a| aliases.get(a)) {
                Some(real) if !modules.contains(&p[..1]) => {
                    real.iter().chain(&p[1..]).cloned().collect()
                }
                _ => p,
            })
            .filter_map(|p| resolve(&p, &modules))
            .filter(|t| *t != m)
            .collect();
        edges.insert(m, to);
    }
    Graph { edges, aliases }
}

/// The study a module belongs to.
fn study_of(m: &[String]) -> Option<String> {
    match m {
        [s, x, ..] if s == "study" => Some(x.clone()),
        _ => None,
    }
}

#[test]
fn no_study_imports_another_and_the_kit_imports_none() {
    let g = graph();
    assert_eq!(
        g.aliases["gyro_envelope"].join("::"),
        "study::dynamic::envelope"
    );
    assert_eq!(g.aliases["noise"].join("::"), "study::noise");
    let mut bad = Vec::new();
    let mut importing = BTreeSet::new();
    for (from, to) in &g.edges {
        for t in to {
            let into = study_of(t);
            match from.first().map(String::as_str) {
                Some("kit") if into.is_some() || t.first().is_some_and(|s| s == "pipeline") => {
                    bad.push(format!("{} uses {}", from.join("::"), t.join("::")))
                }
                Some("study") => {
                    let own = study_of(from);
                    if into.is_some() && into != own {
                        let own = own.unwrap_or_default();
                        if STILL_IMPORTING.contains(&own.as_str()) {
                            importing.insert(own);
                        } else {
                            bad.push(format!("{} uses {}", from.join("::"), t.join("::")));
                        }
                    }
                }
                _ => {}
            }
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
    let listed: BTreeSet<String> = STILL_IMPORTING.iter().map(|s| s.to_string()).collect();
    assert_eq!(
        importing, listed,
        "a study listed as still importing others no longer does: remove it from the list"
    );
}

#[test]
fn no_two_modules_import_each_other() {
    let g = graph();
    // the edge between the two modules just below the lowest common ancestor (a
    // module and the modules inside it count as one)
    let mut up: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (from, to) in &g.edges {
        for t in to {
            let common = from.iter().zip(t).take_while(|(a, b)| a == b).count();
            if common == from.len() || common == t.len() {
                continue;
            }
            up.entry(from[..=common].to_vec())
                .or_default()
                .insert(t[..=common].to_vec());
        }
    }
    // a circle: a module reached again from itself
    let mut circles = Vec::new();
    for start in up.keys() {
        let mut seen = BTreeSet::new();
        let mut stack: Vec<Vec<String>> = up[start].iter().cloned().collect();
        while let Some(m) = stack.pop() {
            if &m == start {
                circles.push(start.join("::"));
                break;
            }
            if seen.insert(m.clone()) {
                stack.extend(up.get(&m).into_iter().flatten().cloned());
            }
        }
    }
    assert!(
        circles.is_empty(),
        "modules on an import circle: {circles:?}"
    );
    // the reading sees the crate's real edges: the studies read the kit
    let study = vec!["study".to_string()];
    assert!(up[&study].contains(&vec!["kit".to_string()]), "{up:?}");
}
