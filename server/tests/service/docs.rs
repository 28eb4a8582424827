//! The reference tables of `docs/` against what the server serves: `docs/API.md` lists exactly
//! the methods and paths of the OpenAPI document, `docs/SPECS.md` exactly the point and sweep
//! fields of `/api/schema`; and every relative link between the repository's Markdown files
//! leads to a file and heading that exist.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use axum::http::StatusCode;

use crate::harness::spawn_app;

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the server crate is in the workspace").to_path_buf()
}

fn read(relative: &str) -> String {
    std::fs::read_to_string(repository().join(relative)).unwrap_or_else(|e| panic!("{relative}: {e}"))
}

/// The cells of each row of a Markdown table (the separator rows left out).
fn rows(markdown: &str) -> impl Iterator<Item = Vec<&str>> {
    markdown
        .lines()
        .filter(|l| l.starts_with('|') && !l.starts_with("|---"))
        .map(|l| l.trim_matches('|').split(" | ").map(str::trim).collect())
}

/// The backquoted names of a table cell such as "`transient_strain`, `window_strain`".
fn names(cell: &str) -> Vec<&str> {
    cell.split(", ").filter_map(|n| n.strip_prefix('`')?.strip_suffix('`')).collect()
}

/// The part of `markdown` under the heading `heading`, up to the next heading of its level.
fn section<'a>(markdown: &'a str, heading: &str) -> &'a str {
    let start = markdown.find(&format!("\n{heading}\n")).unwrap_or_else(|| panic!("no heading {heading:?}"));
    let rest = &markdown[start + heading.len() + 2..];
    let level = heading.split(' ').next().unwrap();
    rest.find(&format!("\n{level} ")).map_or(rest, |end| &rest[..end])
}

fn differences(documented: &BTreeSet<String>, served: &BTreeSet<String>) -> String {
    let missing: Vec<&String> = served.difference(documented).collect();
    let extra: Vec<&String> = documented.difference(served).collect();
    format!("served but not documented: {missing:?}; documented but not served: {extra:?}")
}

#[tokio::test]
async fn the_route_table_of_docs_api_md_is_the_openapi_document() {
    let app = spawn_app().await;
    let (status, document) = app.get("/api/openapi.json").await;
    assert_eq!(status, StatusCode::OK);
    let served: BTreeSet<String> = document["paths"]
        .as_object()
        .expect("paths")
        .iter()
        .flat_map(|(path, item)| {
            item.as_object().expect("a path item").keys().map(move |method| format!("{} {path}", method.to_uppercase()))
        })
        .collect();
    let doc = read("docs/API.md");
    let documented: BTreeSet<String> = rows(section(&doc, "## Routes"))
        .filter(|cells| ["GET", "POST", "PUT", "PATCH", "DELETE"].contains(&cells[0]))
        .map(|cells| format!("{} {}", cells[0], names(cells[1]).first().expect("a path in backquotes")))
        .collect();
    assert!(served.len() > 40, "{} operations served", served.len());
    assert_eq!(documented, served, "{}", differences(&documented, &served));
}

#[tokio::test]
async fn the_field_tables_of_docs_specs_md_are_the_schema() {
    let app = spawn_app().await;
    let (status, schema) = app.get("/api/schema").await;
    assert_eq!(status, StatusCode::OK);
    let doc = read("docs/SPECS.md");
    for (kind, heading, header) in [("point", "## Point fields", "field"), ("sweep", "## Sweep specs", "sweep field")] {
        let served: BTreeSet<String> =
            schema[kind].as_array().expect("fields").iter().map(|f| f["name"].as_str().unwrap().to_string()).collect();
        let mut documented = BTreeSet::new();
        for cells in rows(section(&doc, heading)).filter(|cells| cells[0] != header) {
            for name in names(cells[0]) {
                assert!(documented.insert(name.to_string()), "{kind} field {name} documented twice");
            }
        }
        assert_eq!(documented, served, "{kind} fields: {}", differences(&documented, &served));
    }
}

/// GitHub's anchor of a heading: lower case, punctuation but `-` and `_` dropped, spaces as `-`.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The text of a Markdown file outside its fenced code blocks.
fn prose(markdown: &str) -> String {
    markdown.split("```").step_by(2).collect::<Vec<_>>().join("\n")
}

fn anchors(markdown: &str) -> BTreeSet<String> {
    prose(markdown).lines().filter_map(|l| l.strip_prefix('#')).map(|h| anchor(h.trim_start_matches('#'))).collect()
}

#[test]
fn every_link_between_the_docs_leads_somewhere() {
    let root = repository();
    let mut files = vec![PathBuf::from("README.md"), PathBuf::from("ARCHITECTURE.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path().strip_prefix(&root).unwrap().to_path_buf())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    let mut checked = 0;
    for file in &files {
        let text = prose(&std::fs::read_to_string(root.join(file)).unwrap());
        for link in text.split("](").skip(1).filter_map(|rest| rest.split(')').next()) {
            if link.contains("://") || link.contains(' ') {
                continue;
            }
            let (path, fragment) = link.split_once('#').unwrap_or((link, ""));
            let target = if path.is_empty() { root.join(file) } else { root.join(file).parent().unwrap().join(path) };
            assert!(target.exists(), "{}: the link {link} leads to no file", file.display());
            if !fragment.is_empty() && (path.is_empty() || path.ends_with(".md")) {
                let headings = anchors(&std::fs::read_to_string(&target).unwrap());
                assert!(headings.contains(fragment), "{}: the link {link} leads to no heading", file.display());
            }
            checked += 1;
        }
    }
    assert!(checked > 50, "{checked} links checked");
}
