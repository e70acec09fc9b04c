//! The messages' layouts, for mirrors in other languages: every field's name, offset and size,
//! from the one field list each [`message!`](crate) writes.

use iceoryx2::prelude::ZeroCopySend;

use crate::{
    Command, JointState, ObstacleMsg, ObstacleSet, Status, TaskInfo, TaskRequest, TaskResponse,
    TaskSpec, TaskState, TimeStats, type_name,
};

/// One field of a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Its name.
    pub name: &'static str,
    /// Its offset in the message \[bytes\].
    pub offset: usize,
    /// Its size \[bytes\].
    pub size: usize,
}

/// A message type's field list, in declaration order.
pub trait Fields {
    /// The type's Rust name.
    const NAME: &'static str;
    /// Every field, in declaration order.
    const FIELDS: &'static [Field];
}

/// One message type's entry of [`layout_json`].
fn entry<T: Fields + ZeroCopySend>() -> String {
    let fields: Vec<String> =
        T::FIELDS.iter().map(|f| format!("\"{}\": {}", f.name, f.offset)).collect();
    format!(
        "\"{}\": {{\"type_name\": \"{}\", \"size\": {}, \"align\": {}, \"fields\": {{{}}}}}",
        T::NAME,
        type_name::<T>(),
        size_of::<T>(),
        align_of::<T>(),
        fields.join(", ")
    )
}

/// Offsets of every field of every message type, as JSON (`{"Type": {"size": n,
/// "fields": {"field": offset, …}}, …}`): for mirrors in other languages to check their layout
/// against (iceoryx2 itself compares only name, size and alignment). `hikctl layout` prints it.
pub fn layout_json() -> String {
    let out = [
        entry::<JointState>(),
        entry::<Command>(),
        entry::<TaskSpec>(),
        entry::<TaskRequest>(),
        entry::<TaskInfo>(),
        entry::<TaskResponse>(),
        entry::<ObstacleMsg>(),
        entry::<ObstacleSet>(),
        entry::<TaskState>(),
        entry::<TimeStats>(),
        entry::<Status>(),
    ];
    format!("{{{}}}", out.join(", "))
}
