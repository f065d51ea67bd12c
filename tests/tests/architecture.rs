//! The invariants of ARCHITECTURE.md that a later change could break quietly, checked on the
//! sources (their `use` paths and the names in their code, comments left out) and on the
//! dependency graph (`cargo tree`):
//! - the plant crate links no MAVLink codec, no tokio and no crate above it; no code line of it
//!   or of the simulator's files names MAVLink; the offboard's `reproduce` and `sweep` use it,
//!   not vehicle-sim;
//! - the flight stack names neither the plant nor the simulator nor their types; params imports
//!   nothing of the stack or the vehicle; no degrees x 1e7 are scaled outside `frames`;
//! - the vehicle's domain (autopilot, mission, battery, home, params, vehicle) and the
//!   view's folds (`view::track`, `view::plan`, `view::replay`) name no `crate::server` and no
//!   `tokio`: no I/O, no clock, no wire endpoint;
//! - `offboard` without its `sim` feature links no simulator, and the libraries built without
//!   their `cli` feature compile no clap;
//! - no source file over 600 lines outside its `#[cfg(test)] mod tests { ... }` body, and the
//!   `offboard` binary under 80 lines (functions over 80 lines are clippy's `too_many_lines`,
//!   denied in CI);
//! - every file under `*/src` is named in ARCHITECTURE.md's code map;
//! - no file swaps Home's (north, east) into an ENU pair by hand, and the flight stack reads
//!   the simulator only through its measurements.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The workspace's crates, by folder.
const CRATES: [&str; 6] = [
    "plant",
    "protocol",
    "vehicle-sim",
    "offboard",
    "tests",
    "python",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// Every `.rs` file under `dir` (or `dir` itself if it is one), sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    if dir.is_file() {
        return vec![dir.to_path_buf()];
    }
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = entry.expect("a directory entry").path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The code of a file without its comments (line comments and doc comments), so prose may name
/// what the code must not.
fn code_of(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The names a domain file must not use, and whether `code` uses one.
fn forbidden_in(code: &str) -> Option<&'static str> {
    let words: Vec<&str> = code
        .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
        .collect();
    for w in words {
        if w.starts_with("crate::server") || w.starts_with("vehicle_sim::server") {
            return Some("crate::server");
        }
        if w == "tokio" || w.starts_with("tokio::") {
            return Some("tokio");
        }
    }
    // `use crate::{server, ...}` and `use super::server`.
    let flat: String = code.split_whitespace().collect();
    if flat.contains("crate::{server") || flat.contains(",server,") || flat.contains(",server}") {
        return Some("crate::{server}");
    }
    None
}

#[test]
fn the_protocol_state_machines_do_no_io() {
    // The mission transfer and MAVLink FTP are state machines: files, sockets and clocks are
    // their callers' (FTP reaches files only through its `Files` trait). The check catches
    // what it is for: the FTP folder (`sandbox.rs`) does I/O and is caught.
    let src = root().join("vehicle-sim/src/server");
    for f in [
        "mission/transfer.rs",
        "ftp/protocol.rs",
        "logs/protocol.rs",
        "logs/stream.rs",
    ] {
        let text = std::fs::read_to_string(src.join(f)).expect("readable");
        // The state machine, not its unit tests (which may time themselves).
        let code = code_of(text.split("#[cfg(test)]").next().unwrap_or(""));
        // An address is data (the transfer keys its partner by one); a socket is I/O.
        let io_names = [
            "std::fs",
            "UdpSocket",
            "TcpStream",
            "TcpListener",
            "tokio",
            "Instant::now",
            "SystemTime::now",
            "thread::sleep",
        ];
        for io in io_names {
            assert!(
                !code.contains(io),
                "{f} uses {io}: a state machine does no I/O"
            );
        }
    }
}

#[test]
fn the_vehicles_domain_names_no_server_and_no_tokio() {
    let src = root().join("vehicle-sim/src");
    let domain = [
        "autopilot",
        "mission",
        "vehicle",
        "stack",
        "simulator.rs",
        "battery.rs",
        "home.rs",
        "geofence.rs",
        "failure.rs",
        "params",
        "ulog",
        "view/track.rs",
        "view/plan.rs",
        "view/replay.rs",
    ];
    let mut checked = 0;
    for part in domain {
        for f in rust_files(&src.join(part)) {
            let text = std::fs::read_to_string(&f).expect("readable");
            if let Some(what) = forbidden_in(&code_of(&text)) {
                panic!("{} uses {what}: the domain knows no I/O", f.display());
            }
            checked += 1;
        }
    }
    assert!(checked >= 25, "only {checked} domain files found: moved?");
    // The check itself catches what it is for.
    assert_eq!(
        forbidden_in("use crate::server::Home;"),
        Some("crate::server")
    );
    assert_eq!(
        forbidden_in("let t = tokio::time::Instant::now();"),
        Some("tokio")
    );
    assert_eq!(
        forbidden_in("use crate::{home::Home, server, plant};"),
        Some("crate::{server}")
    );
    assert_eq!(forbidden_in(&code_of("// no tokio here\nlet x = 1;")), None);
}

/// `cargo tree` of `args`, one package name a line; killed after a minute.
fn cargo_tree(args: &[&str]) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = root().join("Cargo.toml");
    let mut child = Command::new(cargo)
        .args(["tree", "--offline", "--locked", "-e", "normal"])
        .args(["--prefix", "none", "--format", "{p}", "--manifest-path"])
        .arg(&manifest)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cargo runs");
    let deadline = Instant::now() + Duration::from_secs(60);
    while child.try_wait().expect("waitable").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("cargo tree {args:?} took over a minute");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn offboard_without_sim_links_no_simulator_and_libraries_compile_no_clap() {
    let fly_only = cargo_tree(&[
        "-p",
        "offboard",
        "--no-default-features",
        "--features",
        "cli",
    ]);
    assert!(
        fly_only.iter().any(|p| p == "clap"),
        "the cli feature brings clap"
    );
    assert!(
        !fly_only.iter().any(|p| p == "vehicle-sim"),
        "offboard without `sim` links vehicle-sim: {fly_only:?}"
    );
    for lib in ["offboard", "vehicle-sim"] {
        let deps = cargo_tree(&["-p", lib, "--no-default-features"]);
        assert!(deps.iter().any(|p| p == "protocol"), "{lib}: {deps:?}");
        for bin_only in ["clap", "anyhow", "indicatif", "tracing-subscriber"] {
            assert!(
                !deps.iter().any(|p| p == bin_only),
                "the {lib} library compiles {bin_only}"
            );
        }
    }
    let full = cargo_tree(&["-p", "offboard"]);
    assert!(
        full.iter().any(|p| p == "vehicle-sim"),
        "default offboard has `sim`"
    );
}

#[test]
fn the_libraries_link_no_pyo3_and_the_binding_writes_no_unsafe() {
    for lib in ["plant", "protocol", "vehicle-sim", "offboard"] {
        for features in [&["--no-default-features"][..], &[]] {
            let mut args = vec!["-p", lib];
            args.extend_from_slice(features);
            let deps = cargo_tree(&args);
            assert!(
                !deps.iter().any(|p| p.starts_with("pyo3") || p == "numpy"),
                "the {lib} library links PyO3 ({features:?})"
            );
        }
    }
    let binding = cargo_tree(&["-p", "zuo-quad-py"]);
    for needed in ["pyo3", "vehicle-sim", "offboard"] {
        assert!(
            binding.iter().any(|p| p == needed),
            "zuo-quad-py: {binding:?}"
        );
    }
    // The binding's unsafe is PyO3's generated glue only (its crate allows the lint for that).
    let files = rust_files(&root().join("python").join("src"));
    assert!(files.len() >= 5, "{files:?}");
    for f in files {
        let code = code_of(&std::fs::read_to_string(&f).expect("readable"));
        assert!(
            !code.contains("unsafe"),
            "{} writes unsafe code",
            f.display()
        );
    }
}

/// Lines of `text` outside the bodies of its inline `#[cfg(test)] mod NAME { ... }` modules: a
/// `#[cfg(test)] mod properties;` in another file counts as the one line it is, and code after a
/// test module counts too.
fn lines_outside_tests(text: &str) -> usize {
    let lines: Vec<&str> = text.lines().collect();
    let (mut counted, mut i) = (0, 0);
    while i < lines.len() {
        let opens_test_module = lines[i].trim() == "#[cfg(test)]"
            && !lines[i].starts_with(' ')
            && lines.get(i + 1).is_some_and(|l| {
                let l = l.trim_start_matches("pub ");
                l.starts_with("mod ") && l.trim_end().ends_with('{')
            });
        if !opens_test_module {
            counted += 1;
            i += 1;
            continue;
        }
        // Skip to the line that closes the module's brace.
        let mut depth = 0i64;
        let mut j = i + 1;
        while j < lines.len() {
            for c in code_of(lines[j]).chars() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            j += 1;
            if depth <= 0 {
                break;
            }
        }
        i = j;
    }
    counted
}

#[test]
fn no_source_file_over_600_lines_and_the_offboard_binary_is_thin() {
    let mut longest = (0, PathBuf::new());
    for krate in CRATES {
        for f in rust_files(&root().join(krate).join("src")) {
            let text = std::fs::read_to_string(&f).expect("readable");
            let n = lines_outside_tests(&text);
            assert!(n <= 600, "{}: {n} lines outside its tests", f.display());
            if n > longest.0 {
                longest = (n, f);
            }
        }
    }
    println!("longest: {} ({} lines)", longest.1.display(), longest.0);
    let main = std::fs::read_to_string(root().join("offboard/src/main.rs")).expect("readable");
    assert!(main.lines().count() < 80, "offboard/src/main.rs grew");
    assert_eq!(lines_outside_tests("a\n#[cfg(test)]\nmod tests {\n}\n"), 1);
    assert_eq!(lines_outside_tests("a\nb\n"), 2);
    // A test module declared in another file is one line; code after an inline one counts.
    assert_eq!(
        lines_outside_tests("#[cfg(test)]\nmod properties;\nfn a() {}\n"),
        3
    );
    let after = "x\n#[cfg(test)]\nmod tests {\n    fn t() {\n    }\n}\nfn b() {}\nfn c() {}\n";
    assert_eq!(lines_outside_tests(after), 3);
}

/// Every `.rs` file under the crates' `src/` folders, as a path from the workspace root (test
/// modules in their own `tests.rs` files left out: they are their module's).
fn modules() -> Vec<String> {
    let mut out = Vec::new();
    for krate in CRATES {
        for f in rust_files(&root().join(krate).join("src")) {
            if f.file_name().is_some_and(|n| n == "tests.rs") {
                continue;
            }
            let rel = f.strip_prefix(root()).expect("inside the workspace");
            out.push(rel.to_string_lossy().replace('\\', "/"));
        }
    }
    out
}

/// The modules `map` does not name (as `` `path` ``).
fn missing_from<'a>(map: &str, modules: &'a [String]) -> Vec<&'a str> {
    modules
        .iter()
        .filter(|m| !map.contains(&format!("`{m}`")))
        .map(String::as_str)
        .collect()
}

#[test]
fn every_module_is_in_the_map() {
    let map = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("readable");
    let all = modules();
    assert!(all.len() > 100, "only {} modules found: moved?", all.len());
    let missing = missing_from(&map, &all);
    assert!(
        missing.is_empty(),
        "ARCHITECTURE.md's code map does not name {missing:?}"
    );
    // The check catches what it is for: a module left out is named.
    let left_out = map.replace("`vehicle-sim/src/stack/loops.rs`", "");
    assert_eq!(
        missing_from(&left_out, &all),
        vec!["vehicle-sim/src/stack/loops.rs"]
    );
}

/// Whether `code` takes Home's `(north, east)` and builds an ENU pair from it by hand.
fn swaps_by_hand(code: &str) -> bool {
    let flat: String = code.split_whitespace().collect();
    let takes_ned = ["let(north,east)=", "let(n,e)="]
        .iter()
        .any(|p| flat.contains(p));
    let builds_enu = [
        "[east,north]",
        "[e,n]",
        "[easteasf32,northasf32]",
        "[easf32,nasf32]",
        "new(east,north",
        "new(e,n",
    ]
    .iter()
    .any(|p| flat.contains(p));
    takes_ned && builds_enu
}

#[test]
fn no_file_swaps_north_and_east_by_hand_and_the_stack_reads_only_measurements() {
    let frames = root().join("plant/src/frames.rs");
    for krate in ["plant", "protocol", "vehicle-sim", "offboard"] {
        for f in rust_files(&root().join(krate).join("src")) {
            if f == frames {
                continue;
            }
            let text = std::fs::read_to_string(&f).expect("readable");
            assert!(
                !swaps_by_hand(&code_of(&text)),
                "{}: north and east swapped by hand; use Home::enu or protocol::frames",
                f.display()
            );
        }
    }
    assert!(swaps_by_hand(
        "let (north, east) = home.local(a, b);\n[east, north]"
    ));
    assert!(!swaps_by_hand("let [east, north] = home.enu(a, b);"));
}

/// The type of each inherent `impl` block of `code` (trait impls left out), by its last name.
fn inherent_impls(code: &str) -> Vec<String> {
    code.lines()
        .filter(|l| l.starts_with("impl") && !l.contains(" for "))
        .filter_map(|l| {
            let rest = l.trim_start_matches("impl");
            // `impl<'a> Name<'a> {`: skip the impl's own generics.
            let rest = match rest.strip_prefix('<') {
                Some(r) => &r[r.find('>')? + 1..],
                None => rest,
            };
            let path = rest.trim().split(['<', '{', ' ']).next()?;
            let name = path.rsplit("::").next()?;
            (!name.is_empty()).then(|| name.to_string())
        })
        .collect()
}

/// The named fields of `struct name` in `code`.
fn fields_of(code: &str, name: &str) -> usize {
    let start = code
        .find(&format!("pub struct {name} {{"))
        .unwrap_or_else(|| panic!("struct {name} not found"));
    let body = &code[start..];
    let end = body.find("\n}").expect("the struct ends");
    body[..end]
        .lines()
        .skip(1)
        .filter(|l| {
            let l = l.trim();
            !l.starts_with("//") && !l.starts_with('#') && l.contains(':')
        })
        .count()
}

#[test]
fn each_type_is_implemented_in_at_most_three_files_and_the_big_two_are_small() {
    for krate in ["plant", "protocol", "vehicle-sim", "offboard", "tests"] {
        let mut files_of: std::collections::BTreeMap<String, Vec<PathBuf>> = Default::default();
        for f in rust_files(&root().join(krate).join("src")) {
            let text = std::fs::read_to_string(&f).expect("readable");
            let mut names = inherent_impls(&code_of(&text));
            names.sort();
            names.dedup();
            for n in names {
                files_of.entry(n).or_default().push(f.clone());
            }
        }
        for (name, files) in &files_of {
            assert!(
                files.len() <= 3,
                "{krate}: impl {name} is spread over {} files: {files:?}",
                files.len()
            );
        }
    }
    assert_eq!(
        inherent_impls("impl<'a> Io<'a> {\nimpl super::Server {\nimpl Default for X {\n"),
        vec!["Io", "Server"]
    );
    let src = root().join("vehicle-sim/src");
    for (file, name) in [("vehicle/mod.rs", "Vehicle"), ("server/mod.rs", "Server")] {
        let code = code_of(&std::fs::read_to_string(src.join(file)).expect("readable"));
        let n = fields_of(&code, name);
        assert!(n <= 12, "{name} has {n} fields");
        assert!(n >= 2, "{name}'s fields not found ({n})");
    }
    assert_eq!(
        fields_of(
            "pub struct A {\n    /// x\n    a: u8,\n    b: u8,\n}\n",
            "A"
        ),
        2
    );
}

/// The identifiers and paths (`a::b`) of `code`.
fn words_of(code: &str) -> Vec<&str> {
    code.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
        .filter(|w| !w.is_empty())
        .collect()
}

/// Whether `code` names `name`, as a word or as a segment of a path.
fn names(code: &str, name: &str) -> bool {
    words_of(code)
        .iter()
        .any(|w| w.split("::").any(|segment| segment == name))
}

/// A file's code before its inline test module, comments left out.
fn code_before_tests(f: &Path) -> String {
    let text = std::fs::read_to_string(f).expect("readable");
    code_of(text.split("\n#[cfg(test)]").next().unwrap_or(""))
}

/// The types the plant crate defines for the world it simulates: every `pub struct` and
/// `pub enum` but those of the model a flight stack shares with it (`model.rs`, `frames.rs`),
/// the crate's error and the measured state (`VehicleState`, what a stack reads).
fn plant_types() -> Vec<String> {
    let mut out = Vec::new();
    for f in rust_files(&root().join("plant/src")) {
        let file = f.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if ["model.rs", "frames.rs", "lib.rs"].contains(&file) {
            continue;
        }
        for line in code_before_tests(&f).lines() {
            for keyword in ["pub struct ", "pub enum "] {
                if let Some(rest) = line.trim().strip_prefix(keyword) {
                    let name: String = rest
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if name != "VehicleState" {
                        out.push(name);
                    }
                }
            }
        }
    }
    out
}

#[test]
fn the_plant_crate_links_no_codec_no_runtime_and_nothing_above_it() {
    let deps = cargo_tree(&["-p", "plant"]);
    assert!(deps.iter().any(|p| p == "nalgebra"), "{deps:?}");
    for above in ["mavlink", "tokio", "protocol", "vehicle-sim", "offboard"] {
        assert!(
            !deps.iter().any(|p| p == above),
            "the plant crate links {above}: {deps:?}"
        );
    }
    // What the paper's reproduction needs is the plant, not the simulator: without `sim` the
    // offboard library has the plant and no vehicle-sim, and its reproduction names none.
    let offboard = cargo_tree(&["-p", "offboard", "--no-default-features"]);
    assert!(offboard.iter().any(|p| p == "plant"), "{offboard:?}");
    for f in ["offboard/src/reproduce.rs", "offboard/src/sweep.rs"] {
        let code = code_of(&std::fs::read_to_string(root().join(f)).expect("readable"));
        assert!(!names(&code, "vehicle_sim"), "{f} uses vehicle-sim");
    }
    let reproduce = code_of(
        &std::fs::read_to_string(root().join("offboard/src/reproduce.rs")).expect("readable"),
    );
    assert!(
        names(&reproduce, "Body"),
        "reproduce steps the plant crate's Body"
    );
}

#[test]
fn no_code_line_of_the_plant_or_the_simulator_names_mavlink() {
    let mut files = rust_files(&root().join("plant/src"));
    for f in ["simulator.rs", "battery.rs", "failure.rs"] {
        files.push(root().join("vehicle-sim/src").join(f));
    }
    assert!(files.len() >= 14, "{files:?}");
    for f in files {
        let code = code_of(&std::fs::read_to_string(&f).expect("readable")).to_lowercase();
        assert!(
            !code.contains("mavlink"),
            "{} names MAVLink: the simulator's side has no wire format",
            f.display()
        );
    }
}

#[test]
fn the_stack_names_neither_the_plant_nor_the_simulator_nor_their_types() {
    let types = plant_types();
    for t in [
        "Plant", "Body", "Contact", "Ground", "State", "Faults", "Airframe",
    ] {
        assert!(types.iter().any(|n| n == t), "{t} not found in {types:?}");
    }
    let mut forbidden: Vec<&str> = vec!["plant", "simulator", "Simulator"];
    forbidden.extend(types.iter().map(String::as_str));
    let files = rust_files(&root().join("vehicle-sim/src/stack"));
    assert!(files.len() >= 8, "{files:?}");
    for f in files {
        let code = code_of(&std::fs::read_to_string(&f).expect("readable"));
        for name in &forbidden {
            assert!(
                !names(&code, name),
                "{} names {name}: the stack reads only its measurements",
                f.display()
            );
        }
    }
    // The check catches what it is for, in a path or as a word, and not in a comment.
    assert!(names("use plant::Contact;", "plant"));
    assert!(names(
        "fn f(c: crate::simulator::Simulator) {}",
        "Simulator"
    ));
    assert!(names("let g = Ground::default();", "Ground"));
    assert!(!names(&code_of("// the plant's ground"), "plant"));
    assert!(!names("Demand::GroundIdle", "Ground"));
}

#[test]
fn params_imports_nothing_of_the_stack_or_the_vehicle() {
    let files = rust_files(&root().join("vehicle-sim/src/params"));
    assert!(files.len() >= 2, "{files:?}");
    for f in files {
        let code = code_of(&std::fs::read_to_string(&f).expect("readable"));
        for w in words_of(&code) {
            let used = ["crate::stack", "crate::vehicle", "vehicle_sim::stack"]
                .iter()
                .any(|p| w.starts_with(p));
            assert!(
                !used,
                "{} uses {w}: params is below the parts that read it",
                f.display()
            );
        }
    }
}

/// Whether `code` scales degrees by 1e7 by hand.
fn scales_degrees_by_hand(code: &str) -> bool {
    // A word is cut at the `-` of `1e-7`: that one is looked for in the text.
    words_of(code).iter().any(|w| ["1e7", "1E7"].contains(w))
        || code.contains("1e-7")
        || code.contains("1E-7")
}

#[test]
fn degrees_e7_are_converted_only_in_frames() {
    let frames = root().join("plant/src/frames.rs");
    for krate in CRATES {
        for f in rust_files(&root().join(krate).join("src")) {
            if f == frames || f.file_name().is_some_and(|n| n == "tests.rs") {
                continue;
            }
            assert!(
                !scales_degrees_by_hand(&code_before_tests(&f)),
                "{}: degrees x 1e7 by hand; use protocol::frames",
                f.display()
            );
        }
    }
    assert!(scales_degrees_by_hand("let lat = m.lat as f64 * 1e-7;"));
    assert!(scales_degrees_by_hand("(lat * 1e7).round() as i32"));
    assert!(!scales_degrees_by_hand(
        "let x = frames::e7_to_degrees(m.lat);"
    ));
}
