//! Layout pins: iceoryx2 checks only type name, size and alignment, so a reordered field would
//! pass its check and deliver garbage. These tests fix every offset (bump PROTOCOL when they
//! change) and prove there is no implicit padding (a mirror in C or Python sees every byte).

use std::mem::{align_of, size_of};

use super::*;

/// The fields of `T` in declaration order ([`layout::Fields`], from the struct's own tokens):
/// offsets must be contiguous and the total the type's size.
fn dense<T: layout::Fields>() {
    let mut next = 0usize;
    for f in T::FIELDS {
        assert_eq!(f.offset, next, "{}.{}", T::NAME, f.name);
        next += f.size;
    }
    assert_eq!(next, size_of::<T>(), "{}: trailing padding", T::NAME);
    assert_eq!(align_of::<T>(), 8, "{}: alignment", T::NAME);
}

#[test]
fn every_message_is_dense_in_declaration_order() {
    dense::<JointState>();
    dense::<Command>();
    dense::<TaskSpec>();
    dense::<TaskRequest>();
    dense::<TaskInfo>();
    dense::<TaskResponse>();
    dense::<ObstacleMsg>();
    dense::<ObstacleSet>();
    dense::<TaskState>();
    dense::<TimeStats>();
    dense::<Status>();
}

#[test]
fn the_layout_json_lists_every_field_of_every_message() {
    let json = layout_json();
    for (name, fields) in [
        (<JointState as layout::Fields>::NAME, <JointState as layout::Fields>::FIELDS),
        (<Status as layout::Fields>::NAME, <Status as layout::Fields>::FIELDS),
        (<TaskSpec as layout::Fields>::NAME, <TaskSpec as layout::Fields>::FIELDS),
    ] {
        assert!(json.contains(&format!("\"{name}\": {{")), "{name}");
        for f in fields {
            assert!(json.contains(&format!("\"{}\": {}", f.name, f.offset)), "{name}.{}", f.name);
        }
    }
    assert_eq!(json.matches("\"type_name\"").count(), 11);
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
