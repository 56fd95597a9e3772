//! The committed fixtures are reproducible: every `ivga generate` command
//! in `fixtures/README.md` gives a byte-identical file again.

use std::path::Path;
use std::process::Command;

const FIXTURES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures");

#[test]
fn fixtures_regenerate_byte_identical() {
    let readme_path = Path::new(FIXTURES).join("README.md");
    let readme = std::fs::read_to_string(&readme_path)
        .unwrap_or_else(|e| panic!("{}: {e}", readme_path.display()));
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let mut checked = 0;
    for line in readme.lines().filter(|l| l.starts_with("ivga generate ")) {
        let mut args: Vec<String> = line.split_whitespace().skip(1).map(String::from).collect();
        let o = args
            .iter()
            .position(|a| a == "-o")
            .unwrap_or_else(|| panic!("no -o in {line:?}"));
        let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join(&args[o + 1]);
        let name = committed
            .file_name()
            .unwrap_or_else(|| panic!("no file name in {line:?}"));
        let fresh = dir.path().join(name);
        args[o + 1] = fresh.to_string_lossy().into_owned();
        let run = Command::new(env!("CARGO_BIN_EXE_ivga"))
            .arg("--quiet")
            .args(&args)
            .output()
            .unwrap_or_else(|e| panic!("running {line:?}: {e}"));
        assert!(
            run.status.success(),
            "{line:?}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let want =
            std::fs::read(&committed).unwrap_or_else(|e| panic!("{}: {e}", committed.display()));
        let got = std::fs::read(&fresh).unwrap_or_else(|e| panic!("{}: {e}", fresh.display()));
        assert!(
            want.len() < 100_000,
            "{} is {} bytes; fixtures stay under 100 KB",
            committed.display(),
            want.len()
        );
        assert!(
            got == want,
            "{line:?} no longer reproduces {}",
            committed.display()
        );
        checked += 1;
    }
    assert_eq!(
        checked,
        5,
        "expected five generate commands in {}",
        readme_path.display()
    );
}

/// The committed files read back through the real readers with the declared
/// number of points, and the three PLY encodings and the XYZ file of the
/// statue hold the same positions.
#[test]
fn fixture_encodings_agree() {
    let read = |name: &str| {
        let path = Path::new(FIXTURES).join(name);
        let src = ivga::scan::open(&path, &Default::default()).unwrap_or_else(|e| panic!("{e}"));
        let mut pos = Vec::new();
        ivga::pipeline::run(
            src.as_ref(),
            &Default::default(),
            &ivga::pipeline::NoProgress,
            |_, b| {
                if let ivga::scan::Batch::Points(p) = b {
                    pos.extend(p.positions);
                }
                Ok(())
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        pos
    };
    let le = read("statue-1k-binary-le.ply");
    assert_eq!(le.len(), 1000);
    for other in [
        "statue-1k-binary-be.ply",
        "statue-1k-ascii.ply",
        "statue-1k.xyz",
    ] {
        assert!(
            read(other) == le,
            "{other} differs from statue-1k-binary-le.ply"
        );
    }
    assert_eq!(read("bas-relief-1k-binary-le.ply").len(), 1000);
}

/// `ivga generate` refuses an existing output (exit 1, the message names
/// `--force`), leaves it as it was, and replaces it with `--force`.
#[test]
fn generate_refuses_to_overwrite_without_force() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let out = dir.path().join("taken.ply");
    std::fs::write(&out, b"keep").unwrap_or_else(|e| panic!("{e}"));
    let run = |force: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_ivga"));
        c.args(["--quiet", "generate", "--points", "10", "-o"])
            .arg(&out);
        if force {
            c.arg("--force");
        }
        c.output().unwrap_or_else(|e| panic!("running ivga: {e}"))
    };
    let refused = run(false);
    assert_eq!(refused.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("already exists") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&out).unwrap_or_default(), b"keep");
    assert!(run(true).status.success());
    assert!(std::fs::read(&out)
        .unwrap_or_default()
        .starts_with(b"ply\n"));
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .map(|d| d.count())
        .into_iter()
        .collect();
    assert_eq!(names, [1], "a temporary file was left behind");
}
