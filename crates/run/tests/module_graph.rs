//! The modules of magevo-run import each other without a loop: a module can be read knowing only
//! the modules below it. This reads the crate's sources (the `use` statements and the
//! `crate::`/`super::`/`self::` paths in code, tests and comments left out) and fails naming the
//! loop when one appears. It stands in for `cargo modules dependencies --acyclic`, which needs a
//! rust-analyzer build that this test does not.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// A module path, `""` for the crate root, `"problem::robot"` for a submodule.
type Module = String;

/// Every `.rs` file under `src` as (module path, source).
fn crate_sources(src: &Path) -> Vec<(Module, String)> {
    let mut out = Vec::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let rel = path.strip_prefix(src).unwrap().with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(parts.last().map(String::as_str), Some("lib" | "mod")) {
                    parts.pop();
                }
                out.push((parts.join("::"), std::fs::read_to_string(&path).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// The source without comments, which name paths they do not import, and without its
/// `#[cfg(test)]` items (to the end of the item's braces, or its `;`), so that code after a test
/// module is still read.
fn code_of(source: &str) -> String {
    let code = source
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    let mut out = String::new();
    let mut rest = code.as_str();
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at..];
        let open = item.find('{');
        let semi = item.find(';');
        let end = match (open, semi) {
            (Some(o), s) if s.is_none_or(|s| o < s) => {
                let mut depth = 0usize;
                let mut end = item.len();
                for (i, c) in item.char_indices().skip(o) {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = i + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                end
            }
            (_, Some(s)) => s + 1,
            _ => item.len(),
        };
        rest = &item[end..];
    }
    out.push_str(rest);
    out
}

/// The paths a `use` tree names, braces expanded: `a::{b, c::{d}}` gives `a::b`, `a::c::d`.
fn expand_use(tree: &str) -> Vec<String> {
    let tree: String = tree.chars().filter(|c| !c.is_whitespace()).collect();
    let Some(open) = tree.find('{') else {
        return vec![tree.split(" as ").next().unwrap_or("").to_string()];
    };
    let prefix = &tree[..open];
    let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
    let mut items = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                items.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    items.push(&inner[start..]);
    items
        .into_iter()
        .filter(|s| !s.is_empty())
        .flat_map(expand_use)
        .map(|s| format!("{prefix}{s}"))
        .collect()
}

/// The module an item path inside `from` refers to: the longest known module its absolute form
/// starts with. Paths into other crates give None.
fn resolve(path: &str, from: &str, modules: &BTreeSet<Module>) -> Option<Module> {
    let mut segments: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
    let mut base: Vec<&str> = from.split("::").filter(|s| !s.is_empty()).collect();
    match segments.first().copied() {
        Some("crate") => {
            base.clear();
            segments.remove(0);
        }
        Some("self") => {
            segments.remove(0);
        }
        Some("super") => {
            while segments.first() == Some(&"super") {
                segments.remove(0);
                base.pop();
            }
        }
        // A path relative to the current module (`use child::Item` in a parent).
        Some(first) if modules.contains(&join(&base, &[first])) => {}
        _ => return None,
    }
    let mut best = join(&base, &[]);
    for n in 1..=segments.len() {
        let candidate = join(&base, &segments[..n]);
        if modules.contains(&candidate) {
            best = candidate;
        }
    }
    Some(best)
}

fn join(base: &[&str], rest: &[&str]) -> Module {
    base.iter()
        .chain(rest)
        .copied()
        .collect::<Vec<_>>()
        .join("::")
}

/// Module -> the modules it imports from (itself left out).
fn import_graph(sources: &[(Module, String)]) -> BTreeMap<Module, BTreeSet<Module>> {
    let modules: BTreeSet<Module> = sources.iter().map(|(m, _)| m.clone()).collect();
    let mut graph = BTreeMap::new();
    for (module, source) in sources {
        let code = code_of(source);
        let mut paths = Vec::new();
        // `use` statements, which may be relative to the module.
        for statement in code.split(';') {
            let s = statement.trim_start();
            let s = s.strip_prefix("pub(crate) ").unwrap_or(s);
            let s = s.strip_prefix("pub ").unwrap_or(s);
            if let Some(tree) = s.strip_prefix("use ") {
                paths.extend(expand_use(tree));
            }
        }
        // Paths written in code: `crate::a::f(..)`, `super::b::T`.
        for anchor in ["crate::", "super::", "self::"] {
            for (i, _) in code.match_indices(anchor) {
                let before = code[..i].chars().next_back();
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                    continue;
                }
                let path: String = code[i..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                    .collect();
                paths.push(path);
            }
        }
        let targets: BTreeSet<Module> = paths
            .iter()
            .filter_map(|p| resolve(p, module, &modules))
            .filter(|t| t != module)
            .collect();
        graph.insert(module.clone(), targets);
    }
    graph
}

/// The first loop found, as the modules around it (first = last), or None.
fn find_loop(graph: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        Open,
        Done,
    }
    fn visit(
        m: &Module,
        graph: &BTreeMap<Module, BTreeSet<Module>>,
        marks: &mut BTreeMap<Module, Mark>,
        path: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        match marks.get(m) {
            Some(Mark::Done) => return None,
            Some(Mark::Open) => {
                let start = path.iter().position(|p| p == m).unwrap();
                let mut cycle = path[start..].to_vec();
                cycle.push(m.clone());
                return Some(cycle);
            }
            None => {}
        }
        marks.insert(m.clone(), Mark::Open);
        path.push(m.clone());
        for next in graph.get(m).into_iter().flatten() {
            if let Some(c) = visit(next, graph, marks, path) {
                return Some(c);
            }
        }
        path.pop();
        marks.insert(m.clone(), Mark::Done);
        None
    }
    let mut marks = BTreeMap::new();
    for m in graph.keys() {
        if let Some(c) = visit(m, graph, &mut marks, &mut Vec::new()) {
            return Some(c);
        }
    }
    None
}

fn shown(cycle: &[Module]) -> String {
    cycle
        .iter()
        .map(|m| if m.is_empty() { "crate" } else { m })
        .collect::<Vec<_>>()
        .join(" -> ")
}

#[test]
fn the_modules_of_magevo_run_import_without_a_loop() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let graph = import_graph(&crate_sources(&src));
    // The reader must see the crate's real imports, or the check below would pass on nothing.
    let optimize = &graph["optimize"];
    assert!(optimize.contains("experiment"), "{optimize:?}");
    assert!(graph["problem::rebuild"].contains("problem::robot"));
    assert!(graph[""].contains("optimize"), "{:?}", graph[""]);
    if let Some(cycle) = find_loop(&graph) {
        panic!(
            "magevo-run's modules import in a loop: {}. Move what both sides need into a \
             module below both.",
            shown(&cycle)
        );
    }
}

#[test]
fn a_loop_is_found_and_named() {
    let sources: Vec<(Module, String)> = [
        ("", "pub mod a;\npub mod b;\npub use a::A;"),
        ("a", "use crate::b::{self, B};\npub struct A;"),
        (
            "b",
            "// use crate::a; (a comment)\npub struct B;\nfn f() { crate::c::g() }",
        ),
        ("c", "pub fn g() { let _ = super::A; }"),
    ]
    .into_iter()
    .map(|(m, s)| (m.to_string(), s.to_string()))
    .collect();
    let graph = import_graph(&sources);
    assert_eq!(graph["a"], BTreeSet::from(["b".to_string()]));
    assert_eq!(graph["b"], BTreeSet::from(["c".to_string()]));
    assert_eq!(graph["c"], BTreeSet::from([String::new()]));
    assert_eq!(
        find_loop(&graph).map(|c| shown(&c)),
        Some("crate -> a -> b -> c -> crate".to_string())
    );
    let mut acyclic = graph.clone();
    acyclic.get_mut("c").unwrap().clear();
    assert_eq!(find_loop(&acyclic), None);
}

#[test]
fn code_after_a_test_module_is_still_read() {
    let src = "use crate::a;\n#[cfg(test)]\nmod tests {\n    use crate::b;\n    fn f() { let _x = 1; }\n}\n\
               use crate::c; // use crate::d\n#[cfg(test)]\nmod more;\nuse crate::e;\n";
    let code = code_of(src);
    for kept in ["crate::a", "crate::c", "crate::e"] {
        assert!(code.contains(kept), "{kept} dropped: {code}");
    }
    for dropped in ["crate::b", "crate::d", "mod more"] {
        assert!(!code.contains(dropped), "{dropped} kept: {code}");
    }
}
