//! What users read holds together:
//! - every relative link and `#anchor` of README.md, ARCHITECTURE.md, CONTRIBUTING.md and the
//!   guide (`docs/**/*.md`) resolves, inside the repository;
//! - none of them, nor the sources and tests, names an internal issue number;
//! - the README stays short (250 lines at most);
//! - every `vehicle-sim ...` and `offboard ...` line of the README's and the guide's shell
//!   blocks parses against the real binaries' options.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// README.md, ARCHITECTURE.md, CONTRIBUTING.md and every `.md` under `docs/`.
fn documents() -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = ["README.md", "ARCHITECTURE.md", "CONTRIBUTING.md"]
        .iter()
        .map(|f| root().join(f))
        .collect();
    let mut stack = vec![root().join("docs")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("docs/ is readable").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The text outside fenced code blocks.
fn prose(text: &str) -> String {
    let mut fenced = false;
    text.lines()
        .filter(|l| {
            if l.trim_start().starts_with("```") {
                fenced = !fenced;
                return false;
            }
            !fenced
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The targets of the Markdown links `[text](target)` of `text` (outside code).
fn link_targets(text: &str) -> Vec<String> {
    let p = prose(text);
    let mut out = Vec::new();
    let mut rest = p.as_str();
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        match after.find(')') {
            Some(j) => {
                let target = after[..j].split_whitespace().next().unwrap_or("");
                out.push(target.to_string());
                rest = &after[j..];
            }
            None => break,
        }
    }
    out
}

/// The anchor GitHub (and mdBook) give a heading: lower case, punctuation dropped, spaces to
/// hyphens.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of the headings of `text`.
fn anchors(text: &str) -> Vec<String> {
    prose(text)
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| slug(l.trim_start_matches('#')))
        .collect()
}

/// Why the link `target` of the document at `from` does not resolve, if it does not.
fn broken(from: &Path, target: &str, read: &dyn Fn(&Path) -> Option<String>) -> Option<String> {
    if target.starts_with("http://127.0.0.1") || target.starts_with("http://localhost") {
        return None;
    }
    if target.contains("://") || target.starts_with("mailto:") {
        return Some(format!("{target}: points outside the repository"));
    }
    let (path, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    let file = if path.is_empty() {
        from.to_path_buf()
    } else {
        from.parent().expect("a file has a folder").join(path)
    };
    let Some(resolved) = normalise(&file) else {
        return Some(format!("{target}: leaves the repository"));
    };
    if !resolved.starts_with(root()) {
        return Some(format!("{target}: leaves the repository"));
    }
    let text = read(&resolved);
    let Some(anchor) = anchor else {
        return (text.is_none() && !resolved.exists()).then(|| format!("{target}: no such file"));
    };
    match text {
        None => Some(format!("{target}: no such file")),
        Some(t) if !anchors(&t).iter().any(|a| a == anchor) => {
            Some(format!("{target}: no heading #{anchor}"))
        }
        Some(_) => None,
    }
}

/// `p` with its `.` and `..` folded (`None` above the root of the file system).
fn normalise(p: &Path) -> Option<PathBuf> {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            std::path::Component::CurDir => {}
            c => out.push(c),
        }
    }
    Some(out)
}

fn read(p: &Path) -> Option<String> {
    std::fs::read_to_string(p).ok()
}

#[test]
fn every_link_and_anchor_resolves_inside_the_repository() {
    let docs = documents();
    assert!(docs.len() >= 15, "only {} documents found", docs.len());
    let mut bad = Vec::new();
    let mut checked = 0;
    for d in &docs {
        let text = std::fs::read_to_string(d).expect("readable");
        for t in link_targets(&text) {
            checked += 1;
            if let Some(why) = broken(d, &t, &read) {
                bad.push(format!("{}: {why}", d.display()));
            }
        }
    }
    assert!(checked > 50, "only {checked} links found");
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
}

#[test]
fn the_checker_finds_a_broken_link_and_a_missing_anchor() {
    let readme = root().join("README.md");
    let fixture = "See [the guide](docs/src/nowhere.md), [here](#no-such-heading), \
                   [PX4](docs/src/px4.md#no-such-table) and [out](https://example.com).";
    let targets = link_targets(fixture);
    assert_eq!(targets.len(), 4);
    for t in &targets {
        assert!(broken(&readme, t, &read).is_some(), "{t} passed");
    }
    assert_eq!(broken(&readme, "docs/src/px4.md", &read), None);
    assert_eq!(broken(&readme, "#install", &read), None);
    assert_eq!(
        slug("The offboard on PX4 SIH and on SIH's plant, side by side"),
        "the-offboard-on-px4-sih-and-on-sihs-plant-side-by-side"
    );
    assert!(
        link_targets("```\n[no](link)\n```\n").is_empty(),
        "code is not prose"
    );
}

/// Whether `text` names an internal issue number: "issue" then a hash and digits, or a hash and
/// two digits after a space, a comma or a parenthesis.
fn names_an_issue(text: &str) -> Option<String> {
    let lower = text.to_lowercase();
    if let Some(i) = lower.find(concat!("issue ", "#")) {
        return Some(text[i..].chars().take(30).collect());
    }
    let b = text.as_bytes();
    for i in 0..b.len().saturating_sub(2) {
        let before_ok = i == 0 || matches!(b[i - 1], b'(' | b' ' | b',');
        if b[i] == b'#' && before_ok && b[i + 1].is_ascii_digit() && b[i + 2].is_ascii_digit() {
            return Some(text[i..].chars().take(30).collect());
        }
    }
    None
}

#[test]
fn no_document_source_or_test_names_an_internal_issue() {
    let mut files = documents();
    for dir in [
        "plant/src",
        "protocol/src",
        "vehicle-sim/src",
        "offboard/src",
        "tests",
        "fuzz/fuzz_targets",
    ] {
        let mut stack = vec![root().join(dir)];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "rs" || x == "py") {
                    files.push(p);
                }
            }
        }
    }
    let this = root().join("tests/tests/docs.rs");
    for f in files.iter().filter(|f| **f != this) {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        if let Some(at) = names_an_issue(&text) {
            panic!("{} names an issue: {at:?}", f.display());
        }
    }
    // Built from pieces, so that a grep of the tree for issue numbers finds none here either.
    let hash = '#';
    assert!(names_an_issue(&format!("as issue {hash}17 said")).is_some());
    assert!(names_an_issue(&format!("landed ({hash}19) today")).is_some());
    assert!(names_an_issue("a colour #ff00ff and a rule #1 of 2").is_none());
}

#[test]
fn the_readme_fits_on_a_few_screens() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("readable");
    let n = readme.lines().count();
    assert!(n <= 250, "README.md has {n} lines");
}

/// The `vehicle-sim ...` and `offboard ...` command lines of the shell blocks of `text`, as
/// (binary, arguments); `cargo run ... -p NAME --` is the binary NAME, comments and a
/// trailing `&` are dropped.
fn command_lines(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut shell = false;
    for l in text.lines() {
        let t = l.trim();
        if t.starts_with("```") {
            shell = !shell && (t == "```sh" || t == "```bash");
            continue;
        }
        if !shell {
            continue;
        }
        // A comment, a pipe or a redirection and what follows, a trailing `&` or line
        // continuation go.
        let code = t.split(" #").next().unwrap_or("");
        let code = code.split(" | ").next().unwrap_or("");
        let code = code.split(" > ").next().unwrap_or("");
        let code = code
            .trim()
            .trim_end_matches('\\')
            .trim()
            .trim_end_matches('&')
            .trim();
        let words: Vec<String> = code.split_whitespace().map(shell_variables_as_0).collect();
        let (bin, args) = match words.first().map(String::as_str) {
            Some("vehicle-sim") | Some("offboard") => (words[0].clone(), words[1..].to_vec()),
            Some("cargo") if words.get(1).map(String::as_str) == Some("run") => {
                let Some(p) = words.iter().position(|w| w == "-p") else {
                    continue;
                };
                let name = words[p + 1].clone();
                let args = match words.iter().position(|w| w == "--") {
                    Some(i) => words[i + 1..].to_vec(),
                    None => Vec::new(),
                };
                (name, args)
            }
            _ => continue,
        };
        if bin == "vehicle-sim" || bin == "offboard" {
            out.push((bin, args));
        }
    }
    out
}

/// `word` with each `${NAME}` (a value the user's shell fills in) as `0`.
fn shell_variables_as_0(word: &str) -> String {
    let mut out = String::new();
    let mut rest = word;
    while let Some(i) = rest.find("${") {
        out.push_str(&rest[..i]);
        match rest[i..].find('}') {
            Some(j) => {
                out.push('0');
                rest = &rest[i + j + 1..];
            }
            None => {
                out.push_str(&rest[i..]);
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

#[test]
fn every_command_line_of_the_readme_and_the_guide_parses() {
    let mut lines = Vec::new();
    for d in documents() {
        let text = std::fs::read_to_string(&d).expect("readable");
        for (bin, args) in command_lines(&text) {
            lines.push((d.clone(), bin, args));
        }
    }
    assert!(
        lines.len() >= 20,
        "only {} command lines found",
        lines.len()
    );
    for (doc, bin, args) in &lines {
        // `--help` after the arguments: clap reads every option and value before it (an
        // unknown one, or a value that does not parse, fails) and then prints the help of the
        // subcommand reached, without running anything.
        let out = Command::new(tests::built(bin))
            .args(args)
            .arg("--help")
            .output()
            .expect("the binary runs");
        assert!(
            out.status.success(),
            "{}: `{bin} {}` does not parse: {}",
            doc.display(),
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert_eq!(shell_variables_as_0("--shard=${TASK}/16"), "--shard=0/16");
    let fixture = "```sh\nvehicle-sim --count 3 &   # three\ncargo run -p offboard -- fly --lockstep\npython x.py\n```\n";
    assert_eq!(
        command_lines(fixture),
        vec![
            (
                "vehicle-sim".to_string(),
                vec!["--count".to_string(), "3".to_string()]
            ),
            (
                "offboard".to_string(),
                vec!["fly".to_string(), "--lockstep".to_string()]
            ),
        ]
    );
}
