//! Shared helpers of hik's end-to-end and conformance tests: where the shared reference data
//! is, how to run `hikd`, a counting allocator, and an independent check of lexicographic
//! optimality.
#![allow(clippy::print_stderr)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

pub mod alloc;
pub mod lexcheck;

/// The repository root (the directory of the workspace `Cargo.toml`).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().expect("repo root")
}

/// `../shared` next to the checkout, if present. Override with `HIK_SHARED_DIR`.
pub fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("HIK_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared"));
    dir.join("vectors").is_dir().then_some(dir)
}

/// The shared data directory, or print a visible skip message and return `None`.
///
/// # Panics
/// When it is absent and `HIK_REQUIRE_SHARED` is set (to anything but `0`): `.ci/run` sets
/// it, since CI always has ../shared, so that a missing directory fails the run instead of
/// skipping a third of it.
pub fn shared_or_skip(test: &str) -> Option<PathBuf> {
    let d = shared_dir();
    if d.is_none() {
        let why = "../shared (reference vectors and robots) is absent; set HIK_SHARED_DIR";
        let required = std::env::var_os("HIK_REQUIRE_SHARED").is_some_and(|v| v != "0");
        assert!(!required, "{test}: {why} (HIK_REQUIRE_SHARED is set)");
        skip(test, why);
    }
    d
}

/// Say that `test` is skipped, and why, where it is always seen (past the harness's output
/// capture; scripts/test.sh counts these lines).
pub fn skip(test: &str, why: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr(), "SKIPPED {test}: {why}");
}

/// The interpreter of a Python venv `target/<name>` holding `packages` from PyPI, made once:
/// built in a temporary directory beside it and renamed into place, so that a failed (or a
/// concurrent) build never leaves half a venv behind. `Err` says which step failed.
pub fn python_venv(name: &str, packages: &[&str]) -> Result<PathBuf, String> {
    let root = repo_root();
    let venv = root.join("target").join(name);
    let python = venv.join("bin/python");
    if python.exists() {
        return Ok(python);
    }
    let tmp = root.join("target").join(format!("{name}.{}", std::process::id()));
    let made = Command::new("python3").args(["-m", "venv"]).arg(&tmp).status();
    if !made.is_ok_and(|s| s.success()) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(format!("python3 -m venv {} failed", tmp.display()));
    }
    let pip =
        Command::new(tmp.join("bin/pip")).args(["install", "--quiet"]).args(packages).status();
    if !pip.is_ok_and(|s| s.success()) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(format!(
            "pip could not install {} (PyPI must be reachable)",
            packages.join(" ")
        ));
    }
    // Another test may have made it meanwhile: then the rename fails and ours goes.
    let _ = std::fs::rename(&tmp, &venv);
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(python)
}

/// Path of the `hikd` binary of the profile these tests were built with, built if needed.
pub fn hikd() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| build_bin("hik-daemon", "hikd"))
}

/// Path of the `hikctl` binary of the profile these tests were built with, built if needed.
pub fn hikctl() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| build_bin("hikctl", "hikctl"))
}

fn build_bin(package: &str, bin: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test>-<hash>
    let profile_dir = exe.parent().and_then(Path::parent).expect("target/<profile>");
    let profile = profile_dir.file_name().and_then(|s| s.to_str()).unwrap_or("debug");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let profile_arg = if profile == "debug" { "dev" } else { profile };
    let status = Command::new(cargo)
        .args(["build", "--quiet", "-p", package, "--bin", bin, "--profile", profile_arg])
        .current_dir(repo_root())
        .status()
        .expect("run cargo build");
    assert!(status.success(), "building {bin} failed");
    let path = profile_dir.join(bin);
    assert!(path.exists(), "{} missing after build", path.display());
    path
}

/// Run `hikd` with `args`.
pub fn run_hikd<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    Command::new(hikd()).args(args).output().expect("run hikd")
}

/// A fresh temporary directory under the system temp dir (removed on drop).
pub struct TempDir(PathBuf);

impl TempDir {
    /// Create one; `tag` goes into its name.
    pub fn new(tag: &str) -> Self {
        static N: hik_daemon::sync::Counter = hik_daemon::sync::Counter::new();
        let n = N.add(1);
        let p = std::env::temp_dir().join(format!("hik-test-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("create temp dir");
        Self(p)
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
