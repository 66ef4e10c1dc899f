//! The source tree's shape: no file-level import cycle inside any crate of the
//! workspace (a newcomer reads each file knowing only the files below it).
//!
//! A file is a module; it depends on another module of its crate where its code (not
//! its comments) names it: `crate::a::b` (the longest path that is a module), an item
//! of `crate::{a, b::c}`, `super::x` in a nested module. A path to an item of the crate
//! root (`crate::Item`) is a dependency on the root; the root depends on a module where
//! its own code names it (`use a::X`, `a::f()`), not where it only declares it
//! (`mod a;`). The test fails on any cycle and prints it.

use std::collections::BTreeMap;
use std::path::Path;

/// The modules of a crate: module path ("" for the root, "a::b" for src/a/b.rs or
/// src/a/b/mod.rs) to source text.
type Sources = BTreeMap<String, String>;

/// The module files under `src` (a crate's source directory), with `root` its root
/// file's name (lib.rs or main.rs).
fn read_crate(src: &Path, root: &str) -> Sources {
    let mut out = Sources::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = path.strip_prefix(src).unwrap().with_extension("");
            let parts: Vec<String> = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            let module = match parts.as_slice() {
                [one] if one == root => String::new(),
                [one] if one == "lib" || one == "main" => continue, // the other root
                [dirs @ .., last] if last == "mod" => dirs.join("::"),
                all => all.join("::"),
            };
            out.insert(module, std::fs::read_to_string(&path).unwrap());
        }
    }
    out
}

/// `text` without its comments (line comments, doc comments and block comments), so
/// that a doc link is not an import.
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let (mut i, mut in_str) = (0, false);
    while i < b.len() {
        if in_str {
            if b[i] == b'\\' {
                i += 2;
                continue;
            }
            if b[i] == b'"' {
                in_str = false;
            }
            i += 1;
            continue;
        }
        if b[i] == b'"' {
            in_str = true;
            i += 1;
        } else if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            while i < b.len() && !b[i..].starts_with(b"*/") {
                i += 1;
            }
            i += 2;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// The identifiers of a path starting at byte `at` of `code` (`a::b::{c, d}` gives
/// the path `a::b` and stops at the brace), and where it ends.
fn path_at(code: &str, at: usize) -> (Vec<&str>, usize) {
    let b = code.as_bytes();
    let mut parts = Vec::new();
    let mut i = at;
    loop {
        let start = i;
        while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
            i += 1;
        }
        if i == start {
            break;
        }
        parts.push(&code[start..i]);
        if code[i..].starts_with("::")
            && code[i + 2..].starts_with(|c: char| c.is_alphanumeric() || c == '_')
        {
            i += 2;
        } else {
            break;
        }
    }
    (parts, i)
}

/// The byte ranges of the inline modules (`mod name { .. }`) and of the macro bodies
/// (`macro_rules! name { .. }`, expanded inside inline modules here) of `code`.
fn inline_modules(code: &str) -> Vec<std::ops::Range<usize>> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let starts = code
        .match_indices("mod ")
        .chain(code.match_indices("macro_rules! "));
    for (at, keyword) in starts {
        // the keyword itself, not the end of a longer name
        if at > 0 && (b[at - 1].is_ascii_alphanumeric() || b[at - 1] == b'_') {
            continue;
        }
        let start = at + keyword.len();
        let (name, end) = path_at(code, start);
        if name.len() != 1 || !code[end..].trim_start().starts_with('{') {
            continue;
        }
        let open = end + code[end..].find('{').unwrap_or(0);
        let mut depth = 0;
        for (i, c) in code[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        out.push(open..open + i);
                        break;
                    }
                }
                _ => {}
            }
        }
    }
    out
}

/// `code` without its `#[cfg(test)]` inline modules: a test may set up its fixtures
/// from any module of the crate.
fn without_tests(code: &str) -> String {
    let mut out = code.to_string();
    let mut ranges: Vec<std::ops::Range<usize>> = inline_modules(code)
        .into_iter()
        .filter(|r| {
            let head = &code[..r.start];
            let decl = head.rfind("mod ").unwrap_or(0);
            code[..decl].trim_end().ends_with("#[cfg(test)]")
        })
        .collect();
    ranges.sort_by_key(|r| std::cmp::Reverse(r.start));
    for r in ranges {
        out.replace_range(r.start..=r.end.min(out.len() - 1), "{}");
    }
    out
}

/// The longest prefix of `parts` below `base` that names a module of `mods`, or `base`
/// itself where none does.
fn module_of(mods: &Sources, base: &[&str], parts: &[&str]) -> String {
    for n in (1..=parts.len()).rev() {
        let cand: Vec<&str> = base.iter().chain(&parts[..n]).copied().collect();
        let cand = cand.join("::");
        if mods.contains_key(&cand) {
            return cand;
        }
    }
    base.join("::")
}

/// The leaves of a use tree (`a::{b::X, Y as Z}` gives `a::b::X` under the name `X`
/// and `a::Y` under `Z`): (name, path) pairs.
fn use_leaves(tree: &str, prefix: &[String], out: &mut Vec<(String, Vec<String>)>) {
    let tree = tree.trim();
    if let Some(open) = tree.find('{') {
        let head: Vec<String> = tree[..open]
            .split("::")
            .map(str::trim)
            .filter(|p| !p.is_empty())
            .map(String::from)
            .collect();
        let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
        let mut path = prefix.to_vec();
        path.extend(head);
        // split at the commas of this level only
        let (mut depth, mut start) = (0, 0);
        for (i, c) in inner.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    use_leaves(&inner[start..i], &path, out);
                    start = i + 1;
                }
                _ => {}
            }
        }
        use_leaves(&inner[start..], &path, out);
        return;
    }
    let (p, alias) = match tree.split_once(" as ") {
        Some((p, a)) => (p.trim(), Some(a.trim())),
        None => (tree, None),
    };
    let mut path = prefix.to_vec();
    path.extend(
        p.split("::")
            .map(str::trim)
            .filter(|x| !x.is_empty())
            .map(String::from),
    );
    if let Some(last) = path.last().cloned() {
        if last != "*" && last != "self" {
            out.push((alias.map_or(last, String::from), path));
        }
    }
}

/// The names the crate root re-exports from its own modules, and the module each comes
/// from (`pub use a::X;` gives X -> a).
fn root_reexports(mods: &Sources) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let code = code_of(mods.get("").map_or("", String::as_str));
    for stmt in code.split(';') {
        let Some(at) = stmt.find("use ") else {
            continue;
        };
        let mut leaves = Vec::new();
        use_leaves(&stmt[at + 4..], &[], &mut leaves);
        for (name, path) in leaves {
            let parts: Vec<&str> = path.iter().map(String::as_str).collect();
            let parts = parts.strip_prefix(&["crate"]).unwrap_or(&parts);
            let m = module_of(mods, &[], parts);
            if !m.is_empty() {
                out.insert(name, m);
            }
        }
    }
    out
}

/// The modules each module depends on, each with the first path that names it (the
/// evidence a failure prints).
fn dependencies(mods: &Sources) -> BTreeMap<String, BTreeMap<String, String>> {
    let reexports = root_reexports(mods);
    // `crate::path`: the module it names, through the root's re-exports
    let target = |parts: &[&str]| -> String {
        let m = module_of(mods, &[], parts);
        match (m.is_empty(), parts.first()) {
            (true, Some(first)) => reexports.get(*first).cloned().unwrap_or(m),
            _ => m,
        }
    };
    let mut out = BTreeMap::new();
    for (module, text) in mods {
        let code = without_tests(&code_of(text));
        let mut deps = BTreeMap::new();
        let mut add = |d: String, why: &str| {
            if d != *module {
                deps.entry(d).or_insert_with(|| why.to_string());
            }
        };
        // crate:: paths, and the items of crate::{...} groups
        for (at, _) in code.match_indices("crate::") {
            if at > 0 && code.as_bytes()[at - 1].is_ascii_alphanumeric() {
                continue; // e.g. `my_crate::`
            }
            let start = at + "crate::".len();
            if code[start..].starts_with('{') {
                let end = code[start..].find('}').map_or(code.len(), |e| start + e);
                for item in code[start + 1..end].split(',') {
                    let item = item.trim();
                    if !item.is_empty() {
                        let (parts, _) = path_at(item, 0);
                        add(target(&parts), &format!("crate::{{{item}}}"));
                    }
                }
            } else {
                let (parts, _) = path_at(&code, start);
                add(target(&parts), &format!("crate::{}", parts.join("::")));
            }
        }
        // super::: the parent module, or inside an inline `mod x { .. }` (tests) the
        // file's own module
        let me: Vec<&str> = if module.is_empty() {
            Vec::new()
        } else {
            module.split("::").collect()
        };
        let inline = inline_modules(&code);
        for (at, _) in code.match_indices("super::") {
            let (parts, _) = path_at(&code, at + "super::".len());
            let why = format!("super::{}", parts.join("::"));
            if inline.iter().any(|r| r.contains(&at)) {
                add(module_of(mods, &me, &parts), &why);
            } else if !me.is_empty() {
                add(module_of(mods, &me[..me.len() - 1], &parts), &why);
            }
        }
        // the root's own uses of its modules (not their declarations)
        if module.is_empty() {
            for line in code.lines() {
                let l = line.trim();
                if l.starts_with("mod ") || l.starts_with("pub mod ") {
                    continue;
                }
                for m in mods.keys().filter(|m| !m.is_empty() && !m.contains("::")) {
                    let mut from = 0;
                    while let Some(k) = l[from..].find(&format!("{m}::")) {
                        let at = from + k;
                        let before = l[..at].chars().last();
                        if before.is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == ':')) {
                            add(m.clone(), l);
                        }
                        from = at + m.len();
                    }
                }
            }
        }
        out.insert(module.clone(), deps);
    }
    out
}

/// A cycle of the dependency graph (the modules in order, the first repeated at the
/// end), if there is one.
fn find_cycle(deps: &BTreeMap<String, BTreeMap<String, String>>) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        deps: &BTreeMap<String, BTreeMap<String, String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(m.to_string(), 1);
        stack.push(m.to_string());
        for d in deps.get(m).into_iter().flat_map(|e| e.keys()) {
            match state.get(d.as_str()).copied().unwrap_or(0) {
                1 => {
                    let from = stack.iter().position(|s| s == d).unwrap_or(0);
                    let mut cycle = stack[from..].to_vec();
                    cycle.push(d.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(d, deps, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in deps.keys() {
        if state.get(m.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(m, deps, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

fn name(m: &str) -> &str {
    if m.is_empty() {
        "(root)"
    } else {
        m
    }
}

/// Every crate of the workspace: no module depends on itself through others.
#[test]
fn no_crate_has_a_file_level_import_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut dirs = vec![(root.join("src"), "lib")];
    for group in ["crates", "plugins"] {
        for entry in std::fs::read_dir(root.join(group)).unwrap() {
            let src = entry.unwrap().path().join("src");
            if src.join("lib.rs").exists() {
                dirs.push((src, "lib"));
            }
        }
    }
    assert!(dirs.len() >= 10, "found {} crates", dirs.len());
    let mut modules = 0;
    let mut cycles = Vec::new();
    for (src, root_file) in &dirs {
        let mods = read_crate(src, root_file);
        modules += mods.len();
        let deps = dependencies(&mods);
        if let Some(cycle) = find_cycle(&deps) {
            let at = src.strip_prefix(root).unwrap_or(src);
            let steps: Vec<String> = cycle
                .windows(2)
                .map(|w| {
                    format!(
                        "{} -> {} (`{}`)",
                        name(&w[0]),
                        name(&w[1]),
                        deps[&w[0]][&w[1]]
                    )
                })
                .collect();
            cycles.push(format!("{}: {}", at.display(), steps.join(", ")));
        }
    }
    assert!(
        cycles.is_empty(),
        "file-level import cycles:\n{}",
        cycles.join("\n")
    );
    eprintln!(
        "architecture: {} crates, {modules} modules, no cycle",
        dirs.len()
    );
}

/// The checker finds what it looks for: a cycle through `crate::` paths, through a
/// `crate::{..}` group, through `super::` and through the root; a doc link or a comment
/// is not a dependency.
#[test]
fn the_cycle_check_sees_each_kind_of_path() {
    let set = |files: &[(&str, &str)]| -> Sources {
        files
            .iter()
            .map(|(m, t)| (m.to_string(), t.to_string()))
            .collect()
    };
    let cyclic = [
        set(&[
            ("", "mod a;\nmod b;\n"),
            ("a", "use crate::b::X;\n"),
            ("b", "fn f() { crate::a::g(); }\n"),
        ]),
        set(&[
            ("", "mod a;\nmod b;\n"),
            ("a", "use crate::{b::X, c};\n"),
            ("b", "use crate::a;\n"),
        ]),
        set(&[
            ("", "mod p;\n"),
            (
                "p",
                "mod q;\nuse q::Y;\npub(crate) fn f() { q::g() }\nfn h() { crate::p::q::g() }\n",
            ),
            ("p::q", "use super::f;\n"),
        ]),
        set(&[
            ("", "mod a;\npub use a::A;\npub struct R;\n"),
            ("a", "use crate::R;\n"),
        ]),
    ];
    for (k, mods) in cyclic.iter().enumerate() {
        assert!(
            find_cycle(&dependencies(mods)).is_some(),
            "case {k}: no cycle found"
        );
    }
    let acyclic = [
        set(&[
            ("", "mod a;\nmod b;\n"),
            (
                "a",
                "/// see [`crate::b`]\n// crate::b::x\nfn f() { let s = \"crate::b\"; }\n",
            ),
            ("b", "use crate::a::X;\n"),
        ]),
        set(&[
            ("", "mod a;\nmod b;\npub use b::B;\n"),
            ("a", "use crate::b::X;\n"),
            ("b", ""),
        ]),
    ];
    for (k, mods) in acyclic.iter().enumerate() {
        assert_eq!(find_cycle(&dependencies(mods)), None, "case {k}");
    }
}
