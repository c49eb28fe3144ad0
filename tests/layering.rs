//! The import layering of `docs/architecture.md`, checked on the sources: a
//! module of `src/` may use only modules of the layers below its own, so
//! nothing imports upwards and no two modules import each other. Every module
//! must be listed in a layer. Inside a module folder no files import each
//! other in a circle either.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Module name → layer index (0 the lowest), from the numbered list under
/// "## Layers" in docs/architecture.md (`1. name, name: what they do`).
fn layers() -> BTreeMap<String, usize> {
    let doc = std::fs::read_to_string(Path::new(ROOT).join("docs/architecture.md")).unwrap();
    let section = doc
        .split("\n## Layers")
        .nth(1)
        .expect("docs/architecture.md has a \"## Layers\" section");
    let section = section.split("\n## ").next().unwrap();
    let mut out = BTreeMap::new();
    let mut layer = 0;
    for line in section.lines() {
        let Some((num, rest)) = line.split_once(". ") else {
            continue;
        };
        if num.is_empty() || !num.chars().all(|c| c.is_ascii_digit()) {
            continue;
        }
        let names = rest.split(':').next().unwrap();
        for name in names.split(',') {
            let name = name.trim().trim_matches('`');
            assert!(!name.is_empty(), "empty module name in: {line}");
            assert!(
                out.insert(name.to_string(), layer).is_none(),
                "{name} listed twice"
            );
        }
        layer += 1;
    }
    assert!(layer > 3, "no layer list found in docs/architecture.md");
    out
}

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file of `src/` belongs to (`main` for main.rs).
fn module_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix(Path::new(ROOT).join("src")).unwrap();
    let first = rel.components().next()?.as_os_str().to_string_lossy();
    let name = first.strip_suffix(".rs").unwrap_or(&first).to_string();
    (name != "lib").then_some(name)
}

/// The code without comments (doc links name modules without importing them).
fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("//") {
            rest = r.find('\n').map_or("", |i| &r[i..]);
        } else if let Some(r) = rest.strip_prefix("/*") {
            rest = r.find("*/").map_or("", |i| &r[i + 2..]);
        } else {
            let c = rest.chars().next().unwrap();
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

/// The top-level modules named after `prefix` (`crate::` in the library,
/// `shellflip::` in the binary): `prefix name` and every first segment of a
/// `prefix {a::b, c}` group.
fn used_modules(code: &str, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    for (i, _) in code.match_indices(prefix) {
        // `$crate::` (in macros) is the crate itself, named from outside.
        let before = code[..i].chars().next_back();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        let rest = &code[i + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut item = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(ident(item.trim()));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 {
                    item.push(c);
                }
            }
            out.push(ident(item.trim()));
        } else {
            let name = ident(rest);
            // An exported macro lives at the crate root: name its module.
            let name = match MACROS.iter().find(|(m, _)| *m == name) {
                Some((_, module)) if rest[name.len()..].starts_with('!') => module.to_string(),
                _ => name,
            };
            out.push(name);
        }
    }
    out.retain(|m| !m.is_empty());
    out
}

/// The crate's exported macros and the module each is defined in.
const MACROS: [(&str, &str); 1] = [("outln", "error")];

#[test]
fn no_module_imports_one_above_it() {
    let layers = layers();
    let mut files = Vec::new();
    sources(&Path::new(ROOT).join("src"), &mut files);
    files.sort();
    let mut upward = Vec::new();
    let mut unlisted = Vec::new();
    for file in &files {
        let Some(module) = module_of(file) else {
            continue;
        };
        let Some(&own) = layers.get(&module) else {
            unlisted.push(module);
            continue;
        };
        let code = strip_comments(&std::fs::read_to_string(file).unwrap());
        let prefix = if module == "main" {
            "shellflip::"
        } else {
            "crate::"
        };
        for dep in used_modules(&code, prefix) {
            if dep == module {
                continue;
            }
            match layers.get(&dep) {
                Some(&theirs) if theirs < own => {}
                Some(_) => upward.push(format!(
                    "{} ({module}) uses {dep}, which is not in a layer below",
                    file.strip_prefix(ROOT).unwrap().display()
                )),
                None => unlisted.push(dep),
            }
        }
    }
    unlisted.sort();
    unlisted.dedup();
    assert!(
        unlisted.is_empty(),
        "modules missing from docs/architecture.md's layers: {unlisted:?}"
    );
    assert!(upward.is_empty(), "imports upwards:\n{}", upward.join("\n"));
}

#[test]
fn the_parser_sees_grouped_and_plain_imports() {
    let code = strip_comments(
        "use crate::{env::Env, error::{Error, Result}, rng};\n\
         // crate::train in a comment\n\
         let x = crate::metrics::table2(); $crate::error::f();",
    );
    assert_eq!(
        used_modules(&code, "crate::"),
        ["env", "error", "rng", "metrics"]
    );
}

/// A module folder of `src/` (`src/ddpg/`, …): the file that declares its
/// files (`mod.rs`, or `ddpg.rs` beside `ddpg/`), its module path
/// (`ddpg`, `env::terrain`) and its files by name (file stem, or the name of a
/// sub-folder module).
struct Folder {
    dir: PathBuf,
    root: PathBuf,
    path: String,
    files: BTreeMap<String, PathBuf>,
}

/// The node of a folder's graph that its declaring file is.
const ROOT_NODE: &str = "mod";

/// Every module folder under `dir` (whose module path is `path`).
fn folders(dir: &Path, path: &str, out: &mut Vec<Folder>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let sub = entry.unwrap().path();
        if !sub.is_dir() {
            continue;
        }
        let name = sub.file_name().unwrap().to_string_lossy().to_string();
        let root = if sub.join("mod.rs").exists() {
            sub.join("mod.rs")
        } else if dir.join(format!("{name}.rs")).exists() {
            dir.join(format!("{name}.rs"))
        } else {
            continue; // data, not a module (`log/foxglove-schemas/`)
        };
        let path = if path.is_empty() {
            name
        } else {
            format!("{path}::{name}")
        };
        let mut files = BTreeMap::new();
        for entry in std::fs::read_dir(&sub).unwrap() {
            let f = entry.unwrap().path();
            let stem = f.file_stem().unwrap().to_string_lossy().to_string();
            if f.extension().is_some_and(|e| e == "rs") && stem != "mod" {
                files.insert(stem, f);
            } else if f.is_dir() && f.join("mod.rs").exists() {
                files.insert(stem, f.join("mod.rs"));
            }
        }
        folders(&sub, &path, out);
        out.push(Folder {
            dir: sub,
            root,
            path,
            files,
        });
    }
}

/// The code before its unit tests (`#[cfg(test)]` to the end), where
/// `super::` names the file itself rather than its folder.
fn without_tests(code: &str) -> &str {
    code.split("#[cfg(test)]").next().unwrap()
}

/// The files of its folder that a file other than the declaring one uses
/// (`code` without comments): each `super::name` and `crate::{path}::name`
/// names file `name`, or the declaring file ([`ROOT_NODE`]) for anything else
/// (an item defined or re-exported there, `super::*`).
fn child_edges(code: &str, path: &str, files: &BTreeMap<String, PathBuf>) -> BTreeSet<String> {
    let code = without_tests(code);
    let mut names = used_modules(code, "super::");
    names.extend(used_modules(code, &format!("crate::{path}::")));
    let mut out: BTreeSet<String> = names
        .into_iter()
        .filter(|n| !matches!(n.as_str(), "super" | "self" | "crate"))
        .map(|n| {
            if files.contains_key(&n) {
                n
            } else {
                ROOT_NODE.to_string()
            }
        })
        .collect();
    if code.contains("super::*") {
        out.insert(ROOT_NODE.to_string());
    }
    out
}

/// The files of its folder that the declaring file uses: each `name::`,
/// `self::name::` or `crate::{path}::name::` of one of `files` (declaring
/// a file, `mod name;`, is not using it).
fn root_edges(code: &str, path: &str, files: &BTreeMap<String, PathBuf>) -> BTreeSet<String> {
    let code = without_tests(code);
    let own = format!("crate::{path}::");
    let mut out = BTreeSet::new();
    for name in files.keys() {
        for (i, _) in code.match_indices(&format!("{name}::")) {
            let before = &code[..i];
            let starts_token = !before
                .chars()
                .next_back()
                .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':');
            if starts_token || before.ends_with("self::") || before.ends_with(&own) {
                out.insert(name.clone());
            }
        }
    }
    out
}

/// The groups of nodes of `graph` that reach each other (its strongly
/// connected components of more than one node): each a circle of imports.
fn circles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    let reach = |from: &str| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut todo = vec![from.to_string()];
        while let Some(n) = todo.pop() {
            for m in graph.get(&n).into_iter().flatten() {
                if seen.insert(m.clone()) {
                    todo.push(m.clone());
                }
            }
        }
        seen
    };
    let reached: BTreeMap<&String, BTreeSet<String>> =
        graph.keys().map(|n| (n, reach(n))).collect();
    let mut out: Vec<Vec<String>> = Vec::new();
    for (n, r) in &reached {
        if !r.contains(*n) || out.iter().any(|c| c.contains(n)) {
            continue;
        }
        let circle: Vec<String> = reached
            .iter()
            .filter(|(m, rm)| r.contains(**m) && rm.contains(*n))
            .map(|(m, _)| (*m).clone())
            .collect();
        out.push(circle);
    }
    out
}

#[test]
fn no_files_of_a_module_folder_import_each_other_in_a_circle() {
    let mut all = Vec::new();
    folders(&Path::new(ROOT).join("src"), "", &mut all);
    assert!(
        all.iter().any(|f| f.path == "ddpg"),
        "no module folder found"
    );
    let mut found = Vec::new();
    for folder in &all {
        let read = |p: &Path| strip_comments(&std::fs::read_to_string(p).unwrap());
        let mut graph = BTreeMap::new();
        let root = read(&folder.root);
        graph.insert(
            ROOT_NODE.to_string(),
            root_edges(&root, &folder.path, &folder.files),
        );
        for (name, file) in &folder.files {
            let mut edges = child_edges(&read(file), &folder.path, &folder.files);
            edges.remove(name);
            graph.insert(name.clone(), edges);
        }
        let shown = |n: &String| match folder.files.get(n) {
            Some(f) => f.strip_prefix(&folder.dir).unwrap().display().to_string(),
            None => folder
                .root
                .file_name()
                .unwrap()
                .to_string_lossy()
                .to_string(),
        };
        for circle in circles(&graph) {
            let names: Vec<String> = circle.iter().map(shown).collect();
            found.push(format!(
                "{}: {}",
                folder.dir.strip_prefix(ROOT).unwrap().display(),
                names.join(", ")
            ));
        }
    }
    assert!(
        found.is_empty(),
        "files of one folder importing each other in a circle:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_folder_graph_sees_sibling_files_the_declaring_file_and_circles() {
    let files: BTreeMap<String, PathBuf> = ["a", "b", "c"]
        .iter()
        .map(|n| (n.to_string(), PathBuf::from(format!("{n}.rs"))))
        .collect();
    let child = strip_comments(
        "use super::{a::X, b};\n// super::c in a comment\nuse super::Item;\n\
         let y = crate::m::c::f();\n#[cfg(test)]\nmod tests { use super::*; }",
    );
    let edges: Vec<String> = child_edges(&child, "m", &files).into_iter().collect();
    assert_eq!(edges, ["a", "b", "c", "mod"]);
    assert!(child_edges("use super::*;", "m", &files).contains(ROOT_NODE));
    let root = "pub mod a;\nmod b;\npub use a::X;\nfn f() { self::c::g(); crate::other::b::h(); }";
    let edges: Vec<String> = root_edges(root, "m", &files).into_iter().collect();
    assert_eq!(edges, ["a", "c"]);
    let graph: BTreeMap<String, BTreeSet<String>> = [
        ("mod", vec!["a"]),
        ("a", vec!["b"]),
        ("b", vec!["mod", "c"]),
        ("c", vec![]),
        ("d", vec!["c"]),
    ]
    .into_iter()
    .map(|(n, e)| (n.to_string(), e.into_iter().map(String::from).collect()))
    .collect();
    assert_eq!(circles(&graph), [["a", "b", "mod"]]);
}

/// The string literals of Rust source `text` (contents as written, escapes
/// left in), comments skipped: `"…"`, `b"…"`, `r"…"`, `r#"…"#`; char
/// literals (`'"'`) and lifetimes are stepped over.
fn string_literals(text: &str) -> Vec<String> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                i = text[i + 2..].find("*/").map_or(b.len(), |j| i + 2 + j + 2);
            }
            b'\'' => {
                // A char literal ('x', '\n', '\'', '"'); otherwise a lifetime.
                if b.get(i + 1) == Some(&b'\\') {
                    i = text[i + 3..].find('\'').map_or(b.len(), |j| i + 3 + j + 1);
                } else {
                    let c = text[i + 1..].chars().next().map_or(0, |c| c.len_utf8());
                    i += if b.get(i + 1 + c) == Some(&b'\'') {
                        c + 2
                    } else {
                        1
                    };
                }
            }
            b'r' if matches!(b.get(i + 1), Some(b'"' | b'#')) && raw_start(b, i) => {
                let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
                let open = i + 1 + hashes;
                if b.get(open) != Some(&b'"') {
                    i += 1;
                    continue;
                }
                let close = format!("\"{}", "#".repeat(hashes));
                let end = text[open + 1..]
                    .find(&close)
                    .map_or(b.len(), |j| open + 1 + j);
                out.push(text[open + 1..end].to_string());
                i = end + close.len();
            }
            b'"' => {
                let mut j = i + 1;
                while j < b.len() && b[j] != b'"' {
                    j += if b[j] == b'\\' { 2 } else { 1 };
                }
                out.push(text[i + 1..j.min(b.len())].to_string());
                i = j + 1;
            }
            _ => i += 1,
        }
    }
    out
}

/// The `r` at `i` opens a raw string: it starts a token (`r"…"`) or follows
/// the `b` that does (`br"…"`).
fn raw_start(b: &[u8], i: usize) -> bool {
    let ident = |p: usize| b[p].is_ascii_alphanumeric() || b[p] == b'_';
    match i.checked_sub(1) {
        None => true,
        Some(p) if !ident(p) => true,
        Some(p) => b[p] == b'b' && p.checked_sub(1).is_none_or(|q| !ident(q)),
    }
}

/// The `--flag`s a string names: `--` then a lower-case letter, not inside
/// a word or a longer run of dashes.
fn flags_in(s: &str) -> Vec<String> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    for (i, _) in s.match_indices("--") {
        let before = i.checked_sub(1).map(|p| b[p]);
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == b'-') {
            continue;
        }
        let rest = &s[i + 2..];
        if !rest.starts_with(|c: char| c.is_ascii_lowercase()) {
            continue;
        }
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        out.push(format!("--{name}"));
    }
    out
}

#[test]
fn no_library_module_names_a_flag() {
    // The library refuses a value by naming its field (`ErrorKind::Invalid`);
    // only `cli` (and `main`) speak of flags. Comments may explain them.
    let mut files = Vec::new();
    sources(&Path::new(ROOT).join("src"), &mut files);
    files.sort();
    let mut named = Vec::new();
    for file in &files {
        if matches!(module_of(file).as_deref(), Some("cli" | "main")) {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        for lit in string_literals(&text) {
            for flag in flags_in(&lit) {
                named.push(format!(
                    "{}: {flag} in \"{lit}\"",
                    file.strip_prefix(ROOT).unwrap().display()
                ));
            }
        }
    }
    assert!(
        named.is_empty(),
        "library modules naming flags (name the field; let cli name the flag):\n{}",
        named.join("\n")
    );
}

#[test]
fn the_scanner_sees_flags_in_strings_only() {
    let code = "/// --doc\n// --line \"--q\"\nlet c = '\"'; fn f<'a>() {}\n\
                /* --block */ let s = \"use --steps, not a--b or ---x or --\\\"\";\n\
                let r = r#\"--raw \"q\" \"#; let u = \"http://x\"; let v = br\"--b\";";
    let lits = string_literals(code);
    assert_eq!(
        lits,
        [
            "use --steps, not a--b or ---x or --\\\"",
            "--raw \"q\" ",
            "http://x",
            "--b"
        ]
    );
    let flags: Vec<String> = lits.iter().flat_map(|l| flags_in(l)).collect();
    assert_eq!(flags, ["--steps", "--raw", "--b"]);
}
