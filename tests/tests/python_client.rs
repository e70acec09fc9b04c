//! The Python client (`client/python`, on iceoryx2's Python bindings) installed into a venv and
//! run against a live `hikd`: its ctypes mirrors match the daemon's layout (`hikctl layout`),
//! and it publishes joint state, pushes and pops a task, gets an error code and reads status.
//!
//! The venv lives in `target/python-venv` (made once, with `iceoryx2==0.9.3` from PyPI);
//! `HIK_PYTHON` names another interpreter that has iceoryx2 0.9.3.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn venv_python() -> PathBuf {
    if let Some(p) = std::env::var_os("HIK_PYTHON") {
        return PathBuf::from(p);
    }
    let root = hik_tests::repo_root();
    let python = hik_tests::python_venv("python-venv", &["iceoryx2==0.9.3", "wheel"])
        .unwrap_or_else(|why| panic!("{why}"));
    // The package itself, from this checkout (its one dependency is already there).
    let ok = Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation"])
        .arg(root.join("client/python"))
        .status()
        .expect("pip install client/python");
    assert!(ok.success(), "installing client/python failed");
    python
}

#[test]
fn the_python_client_talks_to_a_live_daemon() {
    let python = venv_python();
    let prefix = format!("hik-py-{}", std::process::id());
    let dir = hik_tests::TempDir::new("python");
    let layout = dir.path().join("layout.json");
    let out = Command::new(hik_tests::hikctl()).arg("layout").output().expect("hikctl layout");
    assert!(out.status.success());
    std::fs::write(&layout, &out.stdout).unwrap();
    let mut daemon = Command::new(hik_tests::hikd())
        .args(["run", "--prefix", &prefix, "--priority", "0", "--log", "warn", "--duration", "120"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("hikd");
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let c = hik_client::Connection::open(&prefix, "reem-like").unwrap();
        if c.tasks(1).is_ok() {
            break;
        }
        assert!(Instant::now() < end, "hikd did not come up");
        std::thread::sleep(Duration::from_millis(100));
    }
    let script = hik_tests::repo_root().join("client/python/tests/test_live.py");
    let run = Command::new(&python)
        .arg(&script)
        .args([prefix.as_str(), layout.to_str().unwrap()])
        .current_dir(dir.path()) // import the installed package, not the source tree
        .output()
        .expect("python");
    let text =
        String::from_utf8_lossy(&run.stdout).into_owned() + &String::from_utf8_lossy(&run.stderr);
    let _ = Command::new("kill").args(["-TERM", &daemon.id().to_string()]).status();
    let _ = daemon.wait();
    assert!(run.status.success(), "{text}");
    assert!(
        text.contains("layout: all 11 mirrors match") && text.contains("python client: ok"),
        "{text}"
    );
}
