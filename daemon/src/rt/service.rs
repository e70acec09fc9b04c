//! The service thread's part of the task channel: owner and slot bookkeeping, checking a
//! request into a [`Task`](hik_daemon::tasks::Task) (which allocates: never on the cycle
//! thread), and the slot change handed to the cycle through a lock-free ring.

use hik_daemon::control::ClientTask;
use hik_daemon::model::Kinematics;
use hik_daemon::tasks::wire::task_from_spec;
use hik_shm_types::{
    MAX_TASKS, ResultCode, TaskInfo, TaskOp, TaskRequest, TaskResponse, TaskSpec, UPDATE_ACTIVE,
    UPDATE_GAIN, UPDATE_LEVEL, UPDATE_ROWS, UPDATE_TARGET,
};

use super::cycle::Change;

/// What the service thread knows of a slot.
#[derive(Debug, Clone)]
struct Slot {
    owner: u64,
    spec: TaskSpec,
    rows: u32,
}

/// Task slots as the service thread sees them (the cycle holds the tasks themselves).
pub struct TaskBook {
    kin: Kinematics,
    slots: Vec<Option<Slot>>,
    reserved: Vec<u32>,
}

impl TaskBook {
    /// `max_tasks` slots for the robot of `kin`, the `configured` tasks in the first ones
    /// (owner 0: nobody's), `reserved` client levels refused to clients.
    pub fn new(
        kin: Kinematics,
        max_tasks: usize,
        reserved: Vec<u32>,
        configured: &[TaskSpec],
    ) -> Self {
        let mut slots = vec![None; max_tasks.min(MAX_TASKS)];
        for (slot, spec) in slots.iter_mut().zip(configured) {
            let rows = task_from_spec(spec, &kin).map_or(0, |(_, _, t)| t.rows(&kin) as u32);
            *slot = Some(Slot { owner: 0, spec: *spec, rows });
        }
        Self { kin, slots, reserved }
    }

    /// Answer `req`; a change for the cycle comes with it when the request changes a slot.
    /// `send` is called with the change and returns false if the ring is full (→ Busy; the
    /// change is dropped on this thread).
    pub fn handle(
        &mut self,
        req: &TaskRequest,
        send: &mut dyn FnMut(Change) -> bool,
    ) -> TaskResponse {
        let Some(op) = TaskOp::from_u32(req.op) else {
            return TaskResponse::with_code(ResultCode::BadOp);
        };
        if op == TaskOp::List {
            return self.list();
        }
        if req.owner == 0 {
            return TaskResponse::with_code(ResultCode::BadOwner);
        }
        let result = match op {
            TaskOp::Push => self.push(req, send),
            TaskOp::Update => self.update(req, send),
            TaskOp::Pop => self.pop(req, send),
            TaskOp::List => unreachable!("answered above"),
        };
        match result {
            Ok(id) => {
                let mut r = TaskResponse::with_code(ResultCode::Ok);
                r.task = id;
                r
            }
            Err(code) => {
                let mut r = TaskResponse::with_code(code);
                r.task = req.task;
                r
            }
        }
    }

    fn check(&self, spec: &TaskSpec) -> Result<ClientTask, ResultCode> {
        if self.reserved.contains(&spec.level) {
            return Err(ResultCode::ReservedLevel);
        }
        let (level, active, task) = task_from_spec(spec, &self.kin)?;
        Ok(ClientTask { level, active, task })
    }

    fn push(
        &mut self,
        req: &TaskRequest,
        send: &mut dyn FnMut(Change) -> bool,
    ) -> Result<u32, ResultCode> {
        let ct = self.check(&req.spec)?;
        let slot = self.slots.iter().position(Option::is_none).ok_or(ResultCode::TooManyTasks)?;
        let rows = ct.task.rows(&self.kin) as u32;
        if !send(Change { slot: slot as u16, value: Some(ct) }) {
            return Err(ResultCode::Busy);
        }
        self.slots[slot] = Some(Slot { owner: req.owner, spec: req.spec, rows });
        Ok(slot as u32)
    }

    fn own(&self, req: &TaskRequest) -> Result<(usize, &Slot), ResultCode> {
        let i = usize::try_from(req.task).unwrap_or(usize::MAX);
        let s = self.slots.get(i).and_then(Option::as_ref).ok_or(ResultCode::UnknownTask)?;
        if self.reserved.contains(&s.spec.level) {
            return Err(ResultCode::ReservedLevel);
        }
        if s.owner != req.owner {
            return Err(ResultCode::NotOwner);
        }
        Ok((i, s))
    }

    fn update(
        &mut self,
        req: &TaskRequest,
        send: &mut dyn FnMut(Change) -> bool,
    ) -> Result<u32, ResultCode> {
        let (i, s) = self.own(req)?;
        let mut spec = s.spec;
        let n = &req.spec;
        if req.update & UPDATE_TARGET != 0 {
            spec.position = n.position;
            spec.orientation = n.orientation;
            spec.values = n.values;
        }
        if req.update & UPDATE_GAIN != 0 {
            spec.gain = n.gain;
        }
        if req.update & UPDATE_LEVEL != 0 {
            spec.level = n.level;
        }
        if req.update & UPDATE_ACTIVE != 0 {
            spec.active = n.active;
        }
        if req.update & UPDATE_ROWS != 0 {
            spec.options = n.options;
            spec.lo = n.lo;
            spec.hi = n.hi;
            spec.weights = n.weights;
            spec.feed_forward = n.feed_forward;
        }
        let ct = self.check(&spec)?;
        let rows = ct.task.rows(&self.kin) as u32;
        if !send(Change { slot: i as u16, value: Some(ct) }) {
            return Err(ResultCode::Busy);
        }
        let owner = req.owner;
        self.slots[i] = Some(Slot { owner, spec, rows });
        Ok(i as u32)
    }

    fn pop(
        &mut self,
        req: &TaskRequest,
        send: &mut dyn FnMut(Change) -> bool,
    ) -> Result<u32, ResultCode> {
        let (i, _) = self.own(req)?;
        if !send(Change { slot: i as u16, value: None }) {
            return Err(ResultCode::Busy);
        }
        self.slots[i] = None;
        Ok(i as u32)
    }

    fn list(&self) -> TaskResponse {
        let mut r = TaskResponse::with_code(ResultCode::Ok);
        let mut n = 0;
        for (i, s) in self.slots.iter().enumerate() {
            if let Some(s) = s {
                r.list[n] = TaskInfo {
                    id: i as u32,
                    level: s.spec.level,
                    kind: s.spec.kind,
                    active: u32::from(s.spec.active != 0),
                    owner: s.owner,
                    rows: s.rows,
                    reserved: 0,
                };
                n += 1;
            }
        }
        r.count = n as u32;
        r
    }
}

#[cfg(test)]
mod tests {
    use hik_config::ConfigSource;
    use hik_shm_types::{TaskKindCode, encode_name};

    use super::*;

    fn book() -> TaskBook {
        let robot = hik_daemon::setup::load(&ConfigSource::parse("builtin:reem-like")).unwrap();
        let mut gaze = TaskSpec::zeroed();
        gaze.kind = TaskKindCode::Gaze as u32;
        gaze.level = 6;
        gaze.gain = 1.0;
        gaze.frame = encode_name("head_2_link").unwrap();
        gaze.position = [1.0, 0.0, 1.0];
        TaskBook::new(robot.kinematics, 32, vec![5, 6], &[gaze])
    }

    fn spec() -> TaskSpec {
        let mut s = TaskSpec::zeroed();
        s.kind = TaskKindCode::Position as u32;
        s.gain = 1.0;
        s.frame = encode_name("arm_left_7_link").unwrap();
        s
    }

    fn req(op: TaskOp, owner: u64, task: u32, spec: TaskSpec) -> TaskRequest {
        let mut r = TaskRequest::new(op, owner);
        r.task = task;
        r.spec = spec;
        r
    }

    #[test]
    fn owners_updates_reserved_levels_and_a_full_ring() {
        let mut b = book();
        let mut sent = Vec::new();
        let mut send = |c: Change| {
            sent.push((c.slot, c.value.map(|v| (v.level, v.active, v.task.gain))));
            true
        };
        // Slot 0 holds the configured task: nobody may touch it.
        let cfg = b.handle(&req(TaskOp::Pop, 7, 0, TaskSpec::zeroed()), &mut send);
        assert_eq!(ResultCode::from_u32(cfg.code), Some(ResultCode::ReservedLevel));
        let r = b.handle(&req(TaskOp::Push, 7, 0, spec()), &mut send);
        assert_eq!((r.code, r.task), (0, 1));
        let mut reserved = spec();
        reserved.level = 5;
        let r = b.handle(&req(TaskOp::Push, 7, 0, reserved), &mut send);
        assert_eq!(ResultCode::from_u32(r.code), Some(ResultCode::ReservedLevel));
        // Only the fields named by `update` change; the rest comes from the pushed spec.
        let mut u = req(TaskOp::Update, 7, 1, TaskSpec::zeroed());
        u.update = UPDATE_GAIN | UPDATE_ACTIVE;
        u.spec.gain = 4.0;
        u.spec.active = 0;
        assert_eq!(b.handle(&u, &mut send).code, 0);
        let mut other = u;
        other.owner = 8;
        assert_eq!(
            ResultCode::from_u32(b.handle(&other, &mut send).code),
            Some(ResultCode::NotOwner)
        );
        let mut lvl = req(TaskOp::Update, 7, 1, TaskSpec::zeroed());
        lvl.update = UPDATE_LEVEL;
        lvl.spec.level = 5;
        assert_eq!(
            ResultCode::from_u32(b.handle(&lvl, &mut send).code),
            Some(ResultCode::ReservedLevel)
        );
        let list = b.handle(&req(TaskOp::List, 0, 0, TaskSpec::zeroed()), &mut send);
        assert_eq!(list.count, 2);
        assert_eq!((list.list[0].owner, list.list[0].level, list.list[0].rows), (0, 6, 2));
        assert_eq!((list.list[1].owner, list.list[1].active, list.list[1].rows), (7, 0, 3));
        assert_eq!(b.handle(&req(TaskOp::Pop, 7, 1, TaskSpec::zeroed()), &mut send).code, 0);
        assert_eq!(
            sent,
            vec![(1, Some((0, true, 1.0))), (1, Some((0, false, 4.0))), (1, None)],
            "push, update, pop reach the cycle in order"
        );
        // A full ring: Busy, and nothing is recorded.
        let r = b.handle(&req(TaskOp::Push, 7, 0, spec()), &mut |_| false);
        assert_eq!(ResultCode::from_u32(r.code), Some(ResultCode::Busy));
        let list = b.handle(&req(TaskOp::List, 0, 0, TaskSpec::zeroed()), &mut |_| true);
        assert_eq!(list.count, 1, "only the configured task");
    }
}
