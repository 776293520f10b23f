//! The workspace's shape, read from its sources: inside every crate, modules import only
//! downward (no circle of `crate::`/`super::` references between top-level modules, nor
//! between the sibling files of a module directory); no library source file is over 1,200
//! lines; no test file is named after a tracker number.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The workspace's `crates/` folder.
fn crates_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("crates/")
        .to_path_buf()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// A source file's module path under `src/`: `trajectory/path.rs` → `["trajectory", "path"]`,
/// `trajectory/mod.rs` → `["trajectory"]`, `lib.rs` → `[]`.
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("under src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// The paths a file's code (not its comments) names after `crate::` or `super::`, as
/// sequences of leading identifiers: `use crate::{a::X, b}` gives `[a, X]` and `[b]`.
fn references(text: &str, root: &str) -> Vec<Vec<String>> {
    let code: String = text
        .lines()
        .map(|l| match l.trim_start().starts_with("//") {
            true => "",
            false => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let bytes = code.as_bytes();
    let mut out = Vec::new();
    let pattern = format!("{root}::");
    let mut from = 0;
    while let Some(i) = code[from..].find(&pattern) {
        let start = from + i;
        from = start + pattern.len();
        let before = start.checked_sub(1).map(|j| bytes[j]);
        if before.is_some_and(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b':') {
            continue;
        }
        paths_at(&code[from..], Vec::new(), &mut out);
    }
    out
}

/// Reads `a::b::{c, d::e}` at the start of `s`, prefixed by `prefix`.
fn paths_at(s: &str, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let s = s.trim_start();
    if let Some(rest) = s.strip_prefix('{') {
        let mut depth = 0usize;
        let mut item_start = 0;
        for (i, ch) in rest.char_indices() {
            match ch {
                '{' => depth += 1,
                '}' if depth == 0 => {
                    paths_at(&rest[item_start..i], prefix.clone(), out);
                    return;
                }
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    paths_at(&rest[item_start..i], prefix.clone(), out);
                    item_start = i + 1;
                }
                _ => {}
            }
        }
        return;
    }
    let ident: String = s
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .collect();
    if ident.is_empty() {
        if !prefix.is_empty() {
            out.push(prefix);
        }
        return;
    }
    let mut path = prefix;
    path.push(ident.clone());
    match s[ident.len()..].strip_prefix("::") {
        Some(rest) => paths_at(rest, path, out),
        None => out.push(path),
    }
}

/// A circle in `edges`, if there is one (as the modules on it).
fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == m).unwrap_or(0);
                    let mut circle = stack[at..].to_vec();
                    circle.push(m.clone());
                    return Some(circle);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, edges, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

/// The module edges of one crate: between top-level modules, keyed `crate`, and between the
/// sibling files of each module directory, keyed by that directory's module path.
fn module_edges(src: &Path) -> BTreeMap<String, BTreeMap<String, BTreeSet<String>>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(src, f)).collect();
    let mut graphs: BTreeMap<String, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for file in &files {
        let module = module_of(src, file);
        let Some(top) = module.first() else {
            continue; // lib.rs declares; it does not take part
        };
        let text = std::fs::read_to_string(file).expect("readable source");
        for path in references(&text, "crate") {
            if let Some(target) = path.first()
                && target != top
                && modules.contains(std::slice::from_ref(target))
            {
                let g = graphs.entry("crate".into()).or_default();
                g.entry(top.clone()).or_default().insert(target.clone());
            }
        }
        if module.len() >= 2 {
            let parent = &module[..module.len() - 1];
            let me = &module[module.len() - 1];
            for path in references(&text, "super") {
                let Some(target) = path.first() else { continue };
                let mut sibling = parent.to_vec();
                sibling.push(target.clone());
                if target != me && modules.contains(&sibling) {
                    let g = graphs.entry(parent.join("::")).or_default();
                    g.entry(me.clone()).or_default().insert(target.clone());
                }
            }
        }
    }
    graphs
}

#[test]
fn modules_import_only_downward_in_every_crate() {
    let mut circles = Vec::new();
    let mut crates = 0;
    for entry in std::fs::read_dir(crates_dir()).expect("crates/").flatten() {
        let src = entry.path().join("src");
        if !src.is_dir() {
            continue;
        }
        crates += 1;
        let name = entry.file_name().to_string_lossy().to_string();
        for (scope, edges) in module_edges(&src) {
            if let Some(c) = find_cycle(&edges) {
                circles.push(format!("{name} ({scope}): {}", c.join(" -> ")));
            }
        }
    }
    assert!(crates >= 10, "found only {crates} crates under crates/");
    assert!(
        circles.is_empty(),
        "import circles:\n{}",
        circles.join("\n")
    );
}

#[test]
fn the_cycle_finder_sees_a_circle_through_braces_and_super() {
    let refs = references(
        "use crate::{run::{A, B}, plan};\n// crate::ignored\nlet x = crate::opts::C;",
        "crate",
    );
    let firsts: Vec<&str> = refs.iter().map(|p| p[0].as_str()).collect();
    assert_eq!(firsts, ["run", "run", "plan", "opts"]);
    let mut edges = BTreeMap::new();
    for (a, b) in [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")] {
        edges
            .entry(a.to_string())
            .or_insert_with(BTreeSet::new)
            .insert(b.to_string());
    }
    assert!(find_cycle(&edges).is_some());
    edges.get_mut("c").map(|s| s.remove("a"));
    assert_eq!(find_cycle(&edges), None);
}

/// Every crate's Rust files under its folder `sub` (`src`, `tests`).
fn crate_files(sub: &str) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(crates_dir()).expect("crates/").flatten() {
        rust_files(&entry.path().join(sub), &mut files);
    }
    files
}

#[test]
fn no_library_source_file_is_over_1200_lines() {
    let mut long = Vec::new();
    for f in crate_files("src") {
        let lines = std::fs::read_to_string(&f).map_or(0, |t| t.lines().count());
        if lines > 1200 {
            long.push(format!("{} ({lines} lines)", f.display()));
        }
    }
    assert!(long.is_empty(), "over 1,200 lines: {long:?}");
}

#[test]
fn no_test_file_is_named_after_an_issue_number() {
    let named: Vec<String> = crate_files("tests")
        .into_iter()
        .filter(|f| {
            f.file_stem()
                .map(|s| s.to_string_lossy().to_lowercase())
                .is_some_and(|s| {
                    s.starts_with("issue") || s.chars().all(|c| c.is_ascii_digit() || c == '_')
                })
        })
        .map(|f| f.display().to_string())
        .collect();
    assert!(named.is_empty(), "named after an issue: {named:?}");
}
