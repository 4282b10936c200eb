//! The crate's layering, as README's architecture section states it, holds in the source: every
//! path into the crate (`crate::…`, and `super::…` where it climbs to the crate root) in a
//! module's code names a module of a lower layer or the module itself. So no module imports one
//! above it or beside it, and there are no import circles.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The layers, lowest first: a module may use the modules of the layers below its own.
const LAYERS: [&[&str]; 11] = [
    &["rng", "plot", "rt"],
    &["can"],
    &["config"],
    &["model"],
    &["sim", "scenario"],
    &["emulator"],
    &["log", "rig"],
    &["live"],
    &["runtime"],
    &["replay", "sweep"],
    &["cli"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src readable") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The module path of a file below `src` (`src/sim/drop.rs` is `["sim", "drop"]`,
/// `src/sim/mod.rs` is `["sim"]`, `src/lib.rs` is `[]`).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("below src");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// Identifiers that follow `prefix` in `code` (e.g. the `sim` of `crate::sim::drop`).
fn after<'a>(code: &'a str, prefix: &str) -> Vec<&'a str> {
    let mut found = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before_ok = rest[..i]
            .chars()
            .next_back()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        rest = &rest[i + prefix.len()..];
        let end = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        if before_ok {
            found.push(&rest[..end]);
        }
    }
    found
}

/// The crate-level modules one file's code refers to, each with the line it is on.
fn references(src: &Path, file: &Path) -> Vec<(String, usize, String)> {
    let text = std::fs::read_to_string(file).expect("source readable");
    let depth = module_path(src, file).len();
    // From a module `depth` deep, `super::` repeated `depth` times reaches the crate root.
    let to_root = "super::".repeat(depth.max(1));
    let mut refs = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = line.trim_start();
        if code.starts_with("//") {
            continue;
        }
        assert!(
            !(code.contains("crate::{") || depth > 0 && code.contains(&format!("{to_root}{{"))),
            "{}:{}: a grouped import from the crate root hides which modules it uses: {line}",
            file.display(),
            n + 1
        );
        let mut named = after(code, "crate::");
        if depth > 0 {
            // A `super::` in an inline module (`mod tests`) names its parent, not the root:
            // only crate-level module names count.
            named.extend(
                after(code, &to_root)
                    .into_iter()
                    .filter(|m| layer_of(m).is_some()),
            );
        }
        for module in named.into_iter().filter(|m| !m.is_empty()) {
            refs.push((module.to_string(), n + 1, line.trim().to_string()));
        }
    }
    refs
}

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut edges: BTreeMap<(String, String), usize> = BTreeMap::new();
    for file in &files {
        let path = module_path(&src, file);
        let Some(own) = path.first() else {
            continue; // lib.rs and main.rs: the crate root declares the modules
        };
        let own_layer = layer_of(own).unwrap_or_else(|| {
            panic!("src/{own}: a module the layering does not place; add it to LAYERS and README")
        });
        for (used, line, text) in references(&src, file) {
            if used == *own {
                continue;
            }
            let used_layer = layer_of(&used)
                .unwrap_or_else(|| panic!("{}:{line}: unknown module {used}", file.display()));
            *edges.entry((own.clone(), used.clone())).or_default() += 1;
            if used_layer >= own_layer {
                violations.push(format!(
                    "{}:{line}: {own} (layer {own_layer}) uses {used} (layer {used_layer}): {text}",
                    file.strip_prefix(&src).unwrap_or(file).display()
                ));
            }
        }
    }
    assert!(
        violations.is_empty(),
        "imports against the layering:\n{}",
        violations.join("\n")
    );
    // The test reads real imports: the emulator, for one, is built on the reduced model.
    assert!(
        edges.contains_key(&("emulator".into(), "sim".into())),
        "{edges:?}"
    );
    assert!(
        edges.contains_key(&("cli".into(), "runtime".into())),
        "{edges:?}"
    );
}

/// The scanner itself: it sees `crate::` paths and root-reaching `super::` paths, not
/// comments or identifiers that merely end in `crate`.
#[test]
fn the_scanner_finds_crate_paths_and_skips_comments() {
    let dir = tempfile::tempdir().expect("temp dir");
    let src = dir.path();
    std::fs::create_dir_all(src.join("sim")).expect("dir");
    let file = src.join("sim/mod.rs");
    std::fs::write(
        &file,
        "//! see [`crate::cli`]\nuse crate::model::rotor::Rotor;\nlet x = super::config::X;\nlet y = mycrate::emulator::Z;\n",
    )
    .expect("write");
    let found: Vec<String> = references(src, &file).into_iter().map(|r| r.0).collect();
    assert_eq!(found, ["model", "config"]);
    let deep = src.join("sim/drop.rs");
    std::fs::write(&deep, "use super::trace::X;\nuse super::super::log::Y;\n").expect("write");
    let found: Vec<String> = references(src, &deep).into_iter().map(|r| r.0).collect();
    assert_eq!(found, ["log"]);
}
