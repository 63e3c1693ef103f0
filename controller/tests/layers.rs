//! The controller's layers, each using only those before it: linalg ← model ← control ← rt
//! (docs/architecture.md, "Inside the controller"). One crate holds them, so the compiler
//! does not keep the order: this test does, by reading every source file of a layer for a
//! path into a layer above it.

use std::path::Path;

const LAYERS: [&str; 4] = ["linalg", "model", "control", "rt"];

fn sources(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_layer_uses_one_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut found = Vec::new();
    for (i, layer) in LAYERS.iter().enumerate() {
        let mut files = Vec::new();
        sources(&src.join(layer), &mut files);
        assert!(!files.is_empty(), "no sources under src/{layer}");
        for file in files {
            let text = std::fs::read_to_string(&file).unwrap();
            for above in &LAYERS[i + 1..] {
                for (n, line) in text.lines().enumerate() {
                    if line.contains(&format!("crate::{above}::"))
                        || line.contains(&format!("crate::{above}}}"))
                        || line.contains(&format!("crate::{above};"))
                    {
                        found.push(format!("{}:{}: {}", file.display(), n + 1, line.trim()));
                    }
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "a layer uses one above it:\n{}",
        found.join("\n")
    );
}
