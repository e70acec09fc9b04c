//! `hikd check-config`: a resolved summary and exit 0 for good configurations; every error with
//! file, key path and reason, and exit 1, for broken ones.

use std::path::Path;

use hik_tests::{TempDir, run_hikd};

fn check(path: &Path) -> (bool, String, String) {
    let out = run_hikd(["check-config".as_ref(), path.as_os_str()]);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn write(dir: &TempDir, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).expect("write config");
    p
}

#[test]
fn embedded_robots_resolve() {
    for (name, joints, capsules) in [("reem-like", 18, 10), ("arm7", 7, 7)] {
        let out = run_hikd(["check-config", &format!("builtin:{name}")]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(stdout.contains(&format!("controlled joints: {joints}")), "{stdout}");
        assert!(stdout.contains(&format!("capsules: {capsules}")), "{stdout}");
    }
    // The default argument is the default robot.
    let out = run_hikd(["check-config"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("builtin:reem-like"));
}

#[test]
fn a_broken_file_lists_every_error_with_file_key_and_reason() {
    let dir = TempDir::new("cfg-broken");
    let p = write(
        &dir,
        "robot.toml",
        r#"
[robot]
urdf = "builtin:reem-like"
joints = ["torso_1_joint", "arm_left_9_joint", "arm_left_tool_joint", "torso_1_joint"]
[robot.limits.torso_1_joint]
lower = -3.0
velocity = -1
[robot.locked]
head_1_joint = 5.0
[[robot.capsules]]
link = "base_link"
a = [0, 0, 0]
b = [0, 0, 0.1]
radius = 0.1
[[robot.capsules]]
link = "torso_2_link"
a = [0, 0, 0]
b = [0, 0, 0.1]
radius = -0.1
[[robot.capsules]]
link = "head_2_link"
a = [0, 0, 0]
b = [0, 0, 1e9]
radius = 0.1
[[robot.capsules]]
link = "arm_left_9"
a = [0, 0, 0]
b = [0, 0, 0.1]
radius = 0.1
"#,
    );
    let (ok, stdout, stderr) = check(&p);
    assert!(!ok, "must exit 1");
    assert!(stdout.is_empty(), "no summary for a refused configuration: {stdout}");
    for line in [
        "robot.toml: robot.joints[1]: no joint \"arm_left_9_joint\" in the URDF",
        "robot.toml: robot.joints[2]: joint \"arm_left_tool_joint\" is fixed",
        "robot.toml: robot.joints[3]: joint \"torso_1_joint\" is listed more than once",
        "robot.toml: robot.limits.torso_1_joint.lower: lower -3 widens the URDF limit -1.22",
        "robot.toml: robot.limits.torso_1_joint.velocity: -1 is out of range",
        "robot.toml: robot.locked.head_1_joint: 5 is out of range",
        "robot.toml: robot.capsules[1].radius: -0.1 is out of range",
        "robot.toml: robot.capsules[2].b: 1000000000 is out of range",
        "robot.toml: robot.capsules[3].link: no link \"arm_left_9\" in the URDF",
        "9 error(s); configuration refused",
    ] {
        assert!(stderr.contains(line), "missing {line:?} in:\n{stderr}");
    }
}

#[test]
fn syntax_and_schema_errors_name_line_and_key() {
    let dir = TempDir::new("cfg-syntax");
    let cases = [
        ("t1.toml", "rate-hz = \"fast\"\n", "t1.toml:1: rate-hz: invalid type: string \"fast\""),
        (
            "t2.toml",
            "[robot]\nurdf = \"builtin:reem-like\"\nrooot = \"x\"\n",
            "t2.toml:3: robot.rooot: unknown field `rooot`",
        ),
        ("t3.toml", "[robot\nurdf = 3\n", "t3.toml:1: unclosed table"),
        (
            "t4.toml",
            "[robot]\ncapsules = [{ link = \"base_link\", a = [0, 0], b = [0, 0, 1], radius = 0.1 }]\n",
            "t4.toml:2: robot.capsules[0].a: invalid length 2",
        ),
        ("t5.toml", "rate-hz = 0.0\n", "t5.toml: rate-hz: 0 is out of range"),
        (
            "t6.toml",
            "[robot]\nurdf = \"builtin:reem\"\n",
            "t6.toml: robot.urdf: no embedded robot \"reem\"",
        ),
        ("t7.toml", "[robot]\nroot = \"zz\"\n", "t7.toml: robot.root: no link \"zz\" in the URDF"),
        (
            "t8.toml",
            "[robot]\nmimic = \"sometimes\"\n",
            "t8.toml:2: robot.mimic: unknown variant `sometimes`",
        ),
    ];
    for (name, text, expect) in cases {
        let (ok, _, stderr) = check(&write(&dir, name, text));
        assert!(!ok, "{name} must be refused");
        assert!(stderr.contains(expect), "{name}: expected {expect:?} in:\n{stderr}");
    }
    let (ok, _, stderr) = check(&dir.path().join("absent.toml"));
    assert!(!ok && stderr.contains("absent.toml: cannot read the file"), "{stderr}");
}

#[test]
fn urdf_errors_are_reported_at_robot_urdf_with_the_urdf_file() {
    let dir = TempDir::new("cfg-urdf");
    write(
        &dir,
        "broken.urdf",
        "<robot name=\"r\"><link name=\"a\"/><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint></robot>",
    );
    let p = write(&dir, "r.toml", "[robot]\nurdf = \"broken.urdf\"\n");
    let (ok, _, stderr) = check(&p);
    assert!(!ok);
    assert!(stderr.contains("r.toml: robot.urdf: "), "{stderr}");
    assert!(
        stderr.contains("broken.urdf: joint \"j\": child link \"b\" does not exist"),
        "{stderr}"
    );
    let p = write(&dir, "m.toml", "[robot]\nurdf = \"nope.urdf\"\n");
    let (ok, _, stderr) = check(&p);
    assert!(
        !ok && stderr.contains("m.toml: robot.urdf: ") && stderr.contains("nope.urdf: cannot read"),
        "{stderr}"
    );
}

#[test]
fn a_root_below_the_urdf_root_restricts_the_model() {
    let dir = TempDir::new("cfg-root");
    let p = write(
        &dir,
        "arm.toml",
        "[robot]\nurdf = \"builtin:reem-like\"\nroot = \"torso_2_link\"\n\
         [[robot.capsules]]\nlink = \"base_link\"\na = [0, 0, 0]\nb = [0, 0, 0]\nradius = 0.1\n",
    );
    let (ok, _, stderr) = check(&p);
    assert!(!ok);
    assert!(
        stderr.contains("arm.toml: robot.capsules[0].link: link \"base_link\" is not below the root link \"torso_2_link\""),
        "{stderr}"
    );
    let p =
        write(&dir, "ok.toml", "[robot]\nurdf = \"builtin:reem-like\"\nroot = \"torso_2_link\"\n");
    let (ok, stdout, stderr) = check(&p);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("controlled joints: 16"), "{stdout}");
    assert!(
        stdout.contains("links outside the root's subtree (ignored): base_link, torso_1_link"),
        "{stdout}"
    );
}

#[test]
fn talos_upper_body_from_shared_resolves_with_mimic_grippers() {
    let Some(shared) = hik_tests::shared_or_skip("talos_upper_body_from_shared_resolves") else {
        return;
    };
    let urdf = shared.join("robots/talos-upper-body/talos_description/urdf/talos_upper_body.urdf");
    let dir = TempDir::new("cfg-talos");
    let p = write(
        &dir,
        "talos.toml",
        &format!(
            "[robot]\nurdf = \"{}\"\n[robot.locked]\ngripper_left_joint = 0.0\n",
            urdf.display()
        ),
    );
    let (ok, stdout, stderr) = check(&p);
    assert!(ok, "{stderr}");
    // 20 actuated DoF (NOTES.md §5.5), one of them locked here; 12 mimic gripper joints follow.
    assert!(stdout.contains("controlled joints: 19"), "{stdout}");
    assert!(stdout.contains("mimic joints: 12"), "{stdout}");
    assert!(stdout.contains("gripper_left_joint") && stdout.contains("(configured)"), "{stdout}");
}

#[test]
fn configured_tasks_are_checked_against_the_model() {
    let dir = TempDir::new("cfg-tasks");
    let head = "[robot]\nurdf = \"builtin:reem-like\"\n";
    let p = write(
        &dir,
        "ok.toml",
        &format!(
            "{head}[[control.task]]\nkind = \"gaze\"\nlevel = 1\nframe = \"head_2_link\"\n\
             axis = [1.0, 0.0, 0.0]\nposition = [1.0, 0.0, 1.2]\n"
        ),
    );
    let (ok, stdout, stderr) = check(&p);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("configured tasks: 1 [\"gaze@1\"]; reserved client levels [1]"),
        "{stdout}"
    );
    // Names are checked by the configuration, numbers by the same code as a client request.
    let p = write(
        &dir,
        "bad.toml",
        &format!(
            "{head}[[control.task]]\nkind = \"gaze\"\nlevel = 1\nframe = \"head_2_link\"\n\
             axis = [0.0, 0.0, 0.0]\n[[control.task]]\nkind = \"pose\"\nlevel = 0\n\
             frame = \"arm_left_7_link\"\ngain = -1.0\n"
        ),
    );
    let (ok, _, stderr) = check(&p);
    assert!(!ok);
    assert!(stderr.contains("bad.toml: control.task[0]: task refused: bad rows"), "{stderr}");
    assert!(
        stderr.contains("bad.toml: control.task[1]: task refused: gain must be > 0"),
        "{stderr}"
    );
}

/// The Panda from ../shared with MoveIt's `joint_limits.yaml`: its acceleration limits are
/// imported and printed with where they come from; so are the acceleration and jerk limits of
/// Franka's datasheet file.
#[test]
fn a_moveit_joint_limits_file_is_imported_and_printed() {
    let Some(shared) = hik_tests::shared_or_skip("a_moveit_joint_limits_file_is_imported") else {
        return;
    };
    let dir = TempDir::new("cfg-limits");
    let urdf = shared.join("robots/example-robot-data/panda_description/urdf/panda.urdf");
    let moveit = shared.join("robots/panda-limits/joint_limits.yaml");
    let text = format!(
        "[robot]\nurdf = \"{}\"\njoints = [\"panda_joint1\", \"panda_joint2\", \"panda_joint3\", \
         \"panda_joint4\", \"panda_joint5\", \"panda_joint6\", \"panda_joint7\"]\n\
         joint-limits = \"{}\"\n",
        urdf.display(),
        moveit.display()
    );
    let (ok, out, err) = check(&write(&dir, "panda.toml", &text));
    assert!(ok, "{err}");
    let line = out.lines().find(|l| l.contains("panda_joint2")).expect("joint 2 listed");
    assert!(line.contains("1.8750") && line.contains("(imported)"), "{line}");
    assert!(!out.contains("conservative"), "{out}");
    let sheet = shared.join("robots/panda-limits/franka_datasheet.yaml");
    let text = text.replace(&moveit.display().to_string(), &sheet.display().to_string());
    let (ok, out, err) = check(&write(&dir, "sheet.toml", &text));
    assert!(ok, "{err}");
    let line = out.lines().find(|l| l.contains("panda_joint2")).expect("joint 2 listed");
    // Acceleration 7.5 rad/s² and jerk 3 750 rad/s³, both from the file.
    assert!(line.contains("7.5000") && line.contains("3750.0"), "{line}");
    assert_eq!(line.matches("(imported)").count(), 2, "{line}");
}
