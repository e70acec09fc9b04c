//! Layout pins: iceoryx2 checks only type name, size and alignment, so a reordered field would
//! pass its check and deliver garbage. These tests fix every offset (bump PROTOCOL when they
//! change) and prove there is no implicit padding (a mirror in C or Python sees every byte).

use std::mem::{align_of, offset_of, size_of};

use super::*;

/// Fields listed in declaration order with their sizes: offsets must be contiguous and the
/// total the type's size.
macro_rules! dense {
    ($t:ty { $($f:ident : $ft:ty),* $(,)? }) => {{
        let mut next = 0usize;
        $(
            assert_eq!(offset_of!($t, $f), next, concat!(stringify!($t), ".", stringify!($f)));
            next += size_of::<$ft>();
        )*
        assert_eq!(next, size_of::<$t>(), concat!(stringify!($t), ": trailing padding"));
        assert_eq!(align_of::<$t>(), 8, concat!(stringify!($t), ": alignment"));
    }};
}

#[test]
fn every_message_is_dense_in_declaration_order() {
    dense!(JointState {
        stamp_ns: u64,
        sequence: u64,
        dof: u32,
        flags: u32,
        base_pose: [f64; 7],
        position: [f64; MAX_DOF],
        velocity: [f64; MAX_DOF],
    });
    dense!(Command {
        stamp_ns: u64,
        cycle: u64,
        state_sequence: u64,
        flags: u32,
        nv: u32,
        dof: u32,
        state_age_cycles: u32,
        velocity: [f64; MAX_VELOCITY_DOF],
        position: [f64; MAX_DOF],
    });
    dense!(TaskSpec {
        kind: u32,
        level: u32,
        options: u32,
        active: u32,
        axes: u32,
        joint_count: u32,
        gain: f64,
        frame: [u8; NAME_LEN],
        point: [f64; 3],
        position: [f64; 3],
        orientation: [f64; 4],
        joints: [u32; MAX_TASK_ROWS],
        values: [f64; MAX_TASK_ROWS],
        lo: [f64; MAX_TASK_ROWS],
        hi: [f64; MAX_TASK_ROWS],
        weights: [f64; MAX_TASK_ROWS],
        feed_forward: [f64; MAX_TASK_ROWS],
        frame2: [u8; NAME_LEN],
        axis: [f64; 3],
        vertex_count: u32,
        reserved: u32,
        vertices: [[f64; 2]; MAX_TASK_ROWS],
    });
    dense!(TaskRequest {
        op: u32,
        update: u32,
        owner: u64,
        task: u32,
        reserved: u32,
        spec: TaskSpec
    });
    dense!(TaskInfo {
        id: u32,
        level: u32,
        kind: u32,
        active: u32,
        owner: u64,
        rows: u32,
        reserved: u32
    });
    dense!(TaskResponse {
        code: u32,
        task: u32,
        count: u32,
        reserved: u32,
        list: [TaskInfo; MAX_TASKS]
    });
    dense!(ObstacleMsg {
        id: u32,
        shape: u32,
        size: [f64; 3],
        position: [f64; 3],
        orientation: [f64; 4],
        linear_velocity: [f64; 3],
        angular_velocity: [f64; 3],
        ttl_s: f64,
    });
    dense!(ObstacleSet {
        stamp_ns: u64,
        count: u32,
        reserved: u32,
        obstacles: [ObstacleMsg; MAX_OBSTACLES]
    });
    dense!(TaskState { id: u32, level: u32, active: u32, level_satisfied: u32, error_norm: f64 });
    dense!(TimeStats { p50_ns: u64, p90_ns: u64, p99_ns: u64, p999_ns: u64, max_ns: u64 });
    dense!(Status {
        stamp_ns: u64,
        cycle: u64,
        rate_hz: f64,
        flags: u32,
        solver_iterations: u32,
        solver_status: u32,
        collision_rows: u32,
        collision_rows_dropped: u32,
        obstacles: u32,
        min_self_distance: f64,
        min_obstacle_distance: f64,
        overruns: u64,
        skipped_periods: u64,
        stale_cycles: u64,
        invalid_states: u64,
        invalid_obstacles: u64,
        rejected_requests: u64,
        expired_tasks: u64,
        solver_fallbacks: u64,
        collision_unmet: u64,
        cycle_allocations: u64,
        connection_allocations: u64,
        wake: TimeStats,
        compute: TimeStats,
        stages: [TimeStats; 5],
        task_count: u32,
        runtime: u32,
        tasks: [TaskState; MAX_TASKS],
    });
}

#[test]
fn sizes_are_pinned() {
    // The sizes a mirror (C, Python ctypes) must have at this protocol version.
    assert_eq!(PROTOCOL, 4, "sizes below are those of protocol 4");
    assert_eq!(size_of::<JointState>(), 24 + 56 + 2 * 8 * MAX_DOF);
    assert_eq!(size_of::<Command>(), 40 + 8 * (MAX_VELOCITY_DOF + MAX_DOF));
    assert_eq!(
        size_of::<TaskSpec>(),
        32 + NAME_LEN + 80 + 24 + 5 * 8 * MAX_TASK_ROWS + NAME_LEN + 24 + 8 + 16 * MAX_TASK_ROWS
    );
    assert_eq!(size_of::<ObstacleMsg>(), 8 + 17 * 8);
}

#[test]
fn type_names_are_explicit_and_versioned() {
    let names = [
        type_name::<JointState>(),
        type_name::<Command>(),
        type_name::<TaskSpec>(),
        type_name::<TaskRequest>(),
        type_name::<TaskInfo>(),
        type_name::<TaskResponse>(),
        type_name::<ObstacleMsg>(),
        type_name::<ObstacleSet>(),
        type_name::<TaskState>(),
        type_name::<TimeStats>(),
        type_name::<Status>(),
    ];
    let suffix = format!("/v{PROTOCOL}");
    for n in names {
        assert!(n.starts_with("hik.") && n.ends_with(&suffix), "{n}");
        assert!(!n.contains("::"), "{n}: a Rust path would change with a module move");
    }
    let mut sorted = names.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(sorted.len(), names.len(), "type names are unique");
}

#[test]
fn codes_round_trip() {
    for v in 0..32 {
        if let Some(c) = ResultCode::from_u32(v) {
            assert_eq!(c as u32, v);
            assert!(!c.as_str().is_empty());
        }
        if let Some(op) = TaskOp::from_u32(v) {
            assert_eq!(op as u32, v);
        }
        if let Some(k) = TaskKindCode::from_u32(v) {
            assert_eq!(k as u32, v);
        }
        if let Some(s) = ShapeCode::from_u32(v) {
            assert_eq!(s as u32, v);
        }
    }
    assert_eq!(ResultCode::from_u32(15), Some(ResultCode::NoMass));
    assert_eq!(ResultCode::from_u32(16), None);
}

#[test]
fn names_encode_and_decode() {
    let n = encode_name("arm_left_7_link").unwrap();
    assert_eq!(decode_name(&n), Some("arm_left_7_link"));
    assert!(encode_name(&"x".repeat(NAME_LEN + 1)).is_none());
    assert!(encode_name("a\0b").is_none());
    let full = encode_name(&"y".repeat(NAME_LEN)).unwrap();
    assert_eq!(decode_name(&full).map(str::len), Some(NAME_LEN));
    let mut bad = [0u8; NAME_LEN];
    bad[0] = 0xff;
    assert_eq!(decode_name(&bad), None);
    assert_eq!(service_name("hik", "reem-like", Channel::Tasks), "hik/reem-like/tasks");
}
