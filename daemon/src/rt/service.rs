//! The service thread's part of the task channel: owner and slot bookkeeping, checking a
//! request into a [`Task`](hik_daemon::tasks::Task) (which allocates: never on the cycle
//! thread), and the slot change handed to the cycle through a lock-free ring.

use hik_daemon::control::ClientTask;
use hik_daemon::model::Kinematics;
use hik_daemon::wire::task_from_spec;
use hik_shm_types::{
    MAX_TASKS, ResultCode, TaskInfo, TaskOp, TaskRequest, TaskResponse, TaskSpec, UPDATE_ACTIVE,
    UPDATE_GAIN, UPDATE_LEVEL, UPDATE_ROWS, UPDATE_TARGET,
};

use std::time::{Duration, Instant};

use super::cycle::Change;

/// What the service thread knows of a slot.
#[derive(Debug, Clone)]
struct Slot {
    owner: u64,
    spec: TaskSpec,
    rows: u32,
    /// The owner had a live owner node when it pushed: the task lives as long as it does.
    tracked: bool,
}

/// Task slots as the service thread sees them (the cycle holds the tasks themselves).
pub struct TaskBook {
    kin: Kinematics,
    slots: Vec<Option<Slot>>,
    reserved: Vec<u32>,
    admins: Vec<u64>,
    /// Owner tokens with a live owner node, as of the last [`TaskBook::set_alive`].
    alive: Vec<u64>,
    /// Tracked owners not alive, with the time they were first seen so.
    gone: Vec<(u64, Instant)>,
}

/// A task popped because its owner was gone (for the log).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Expired {
    /// The slot (task id).
    pub task: u32,
    /// Its owner.
    pub owner: u64,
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
            *slot = Some(Slot { owner: 0, spec: *spec, rows, tracked: false });
        }
        Self { kin, slots, reserved, admins: Vec::new(), alive: Vec::new(), gone: Vec::new() }
    }

    /// Owner tokens that may update and pop any client's task (`daemon.admins`).
    pub fn set_admins(&mut self, admins: Vec<u64>) {
        self.admins = admins;
    }

    /// Whether `owner` had a live owner node at the last [`TaskBook::set_alive`].
    pub fn is_alive(&self, owner: u64) -> bool {
        self.alive.contains(&owner)
    }

    /// The owners with a live owner node now (from the node list).
    pub fn set_alive(&mut self, alive: Vec<u64>) {
        self.alive = alive;
    }

    /// Pop the tasks of tracked owners that have had no live owner node for `timeout` (as of
    /// `now`); the popped tasks are appended to `expired`. A pop the ring refuses is retried at
    /// the next call.
    pub fn expire(
        &mut self,
        now: Instant,
        timeout: Duration,
        send: &mut dyn FnMut(Change) -> bool,
        expired: &mut Vec<Expired>,
    ) {
        let alive = std::mem::take(&mut self.alive);
        self.gone.retain(|(o, _)| !alive.contains(o));
        for s in self.slots.iter().flatten() {
            if s.tracked
                && !alive.contains(&s.owner)
                && !self.gone.iter().any(|(o, _)| *o == s.owner)
            {
                self.gone.push((s.owner, now));
            }
        }
        for i in 0..self.slots.len() {
            let Some(s) = &self.slots[i] else { continue };
            let since = self.gone.iter().find(|(o, _)| *o == s.owner).map(|(_, t)| *t);
            if s.tracked
                && since.is_some_and(|t| now.saturating_duration_since(t) >= timeout)
                && send(Change { slot: i as u16, value: None })
            {
                expired.push(Expired { task: i as u32, owner: s.owner });
                self.slots[i] = None;
            }
        }
        let slots = &self.slots;
        self.gone.retain(|(o, _)| slots.iter().flatten().any(|s| s.tracked && s.owner == *o));
        self.alive = alive;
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
        let tracked = self.is_alive(req.owner);
        self.slots[slot] = Some(Slot { owner: req.owner, spec: req.spec, rows, tracked });
        Ok(slot as u32)
    }

    fn own(&self, req: &TaskRequest) -> Result<(usize, &Slot), ResultCode> {
        let i = usize::try_from(req.task).unwrap_or(usize::MAX);
        let s = self.slots.get(i).and_then(Option::as_ref).ok_or(ResultCode::UnknownTask)?;
        if self.reserved.contains(&s.spec.level) {
            return Err(ResultCode::ReservedLevel);
        }
        if s.owner != req.owner && !self.admins.contains(&req.owner) {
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
        // The task stays its owner's (an administrator's update does not take it over).
        let (owner, tracked) = (s.owner, s.tracked);
        self.slots[i] = Some(Slot { owner, spec, rows, tracked });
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

    #[test]
    fn administrators_may_update_and_pop_any_task_but_it_stays_its_owners() {
        let mut b = book();
        b.set_admins(vec![99]);
        let mut send = |_: Change| true;
        let r = b.handle(&req(TaskOp::Push, 7, 0, spec()), &mut send);
        assert_eq!(r.code, 0);
        let mut u = req(TaskOp::Update, 99, r.task, TaskSpec::zeroed());
        u.update = UPDATE_GAIN;
        u.spec.gain = 3.0;
        assert_eq!(b.handle(&u, &mut send).code, 0, "an administrator updates");
        let list = b.handle(&req(TaskOp::List, 1, 0, TaskSpec::zeroed()), &mut send);
        assert_eq!(list.list[1].owner, 7, "still the pusher's");
        let mut pop = req(TaskOp::Pop, 8, r.task, TaskSpec::zeroed());
        assert_eq!(
            ResultCode::from_u32(b.handle(&pop, &mut send).code),
            Some(ResultCode::NotOwner)
        );
        pop.owner = 99;
        assert_eq!(b.handle(&pop, &mut send).code, 0, "an administrator pops");
        // Not the configured tasks: their levels are reserved for everybody.
        let cfg = b.handle(&req(TaskOp::Pop, 99, 0, TaskSpec::zeroed()), &mut send);
        assert_eq!(ResultCode::from_u32(cfg.code), Some(ResultCode::ReservedLevel));
    }

    #[test]
    fn the_tasks_of_a_tracked_owner_gone_for_the_timeout_are_popped() {
        let mut b = book();
        let mut sent = Vec::new();
        let mut send = |c: Change| {
            sent.push((c.slot, c.value.is_some()));
            true
        };
        b.set_alive(vec![7]);
        let t7 = b.handle(&req(TaskOp::Push, 7, 0, spec()), &mut send).task;
        let t7b = b.handle(&req(TaskOp::Push, 7, 0, spec()), &mut send).task;
        // Owner 8 has no owner node: its task is not tracked and lives until popped.
        let t8 = b.handle(&req(TaskOp::Push, 8, 0, spec()), &mut send).task;
        let (t0, timeout) = (Instant::now(), Duration::from_millis(500));
        let mut expired = Vec::new();
        b.expire(t0, timeout, &mut send, &mut expired);
        assert!(expired.is_empty(), "alive");
        b.set_alive(vec![]);
        b.expire(t0 + Duration::from_millis(100), timeout, &mut send, &mut expired);
        assert!(expired.is_empty(), "gone, not yet for the timeout");
        // Back in time: the clock restarts.
        b.set_alive(vec![7]);
        b.expire(t0 + Duration::from_millis(200), timeout, &mut send, &mut expired);
        b.set_alive(vec![]);
        b.expire(t0 + Duration::from_millis(300), timeout, &mut send, &mut expired);
        b.expire(t0 + Duration::from_millis(700), timeout, &mut send, &mut expired);
        assert!(expired.is_empty(), "gone since 300 ms: 400 ms < the timeout");
        // A full ring: retried at the next call.
        b.expire(t0 + Duration::from_millis(800), timeout, &mut |_| false, &mut expired);
        assert!(expired.is_empty());
        b.expire(t0 + Duration::from_millis(900), timeout, &mut send, &mut expired);
        assert_eq!(expired, vec![Expired { task: t7, owner: 7 }, Expired { task: t7b, owner: 7 }]);
        let list = b.handle(&req(TaskOp::List, 1, 0, TaskSpec::zeroed()), &mut send);
        let ids: Vec<u32> = list.list[..list.count as usize].iter().map(|t| t.id).collect();
        assert_eq!(ids, vec![0, t8], "the configured task and the untracked one stay");
        assert!(sent.contains(&(t7 as u16, false)) && sent.contains(&(t7b as u16, false)));
    }

    /// Fuzzing of task requests as they arrive from shared memory (every field of the request
    /// and its spec from random bits, half of them near-valid so that the later checks are
    /// reached), through `TaskBook::handle` with a ring that is sometimes full: never a panic,
    /// always a known result code, and the book stays consistent. `HIK_FUZZ_CASES` requests
    /// (default 20 000; README.md records the larger run).
    #[test]
    fn arbitrary_task_requests_get_a_result_code_and_leave_the_book_consistent() {
        use hik_daemon::rng::SplitMix64;
        let n: usize =
            std::env::var("HIK_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000);
        let mut b = book();
        b.set_admins(vec![5]);
        b.set_alive(vec![7]);
        let mut r = SplitMix64::new(0xF022_0004);
        let bits_f64 = |r: &mut SplitMix64, sane: bool| {
            if sane { r.uniform(-2.0, 2.0) } else { f64::from_bits(r.next_u64()) }
        };
        let frames = ["arm_left_7_link", "head_2_link", "nope"];
        let mut codes = std::collections::BTreeMap::<u32, usize>::new();
        for case in 0..n {
            let sane = case % 2 == 1;
            let small = |r: &mut SplitMix64, m: u64| {
                if sane { (r.next_u64() % m) as u32 } else { r.next_u64() as u32 }
            };
            let mut spec = TaskSpec::zeroed();
            spec.kind = small(&mut r, 10);
            spec.level = small(&mut r, 9);
            spec.options = small(&mut r, 4);
            spec.active = small(&mut r, 2);
            spec.axes = small(&mut r, 8);
            spec.joint_count = small(&mut r, 40);
            spec.gain = if sane { r.uniform(0.0, 20.0) } else { bits_f64(&mut r, false) };
            if sane {
                spec.frame = encode_name(frames[(r.next_u64() % 3) as usize]).unwrap();
                spec.frame2 = encode_name(frames[(r.next_u64() % 3) as usize]).unwrap();
                spec.orientation = [0.0, 0.0, 0.0, 1.0];
            } else {
                for c in spec.frame.iter_mut().chain(spec.frame2.iter_mut()) {
                    *c = r.next_u64() as u8;
                }
                for v in &mut spec.orientation {
                    *v = bits_f64(&mut r, false);
                }
            }
            for v in spec.point.iter_mut().chain(&mut spec.position).chain(&mut spec.axis) {
                *v = bits_f64(&mut r, sane);
            }
            for k in 0..spec.values.len() {
                spec.joints[k] = small(&mut r, 40);
                spec.values[k] = bits_f64(&mut r, sane);
                spec.lo[k] = bits_f64(&mut r, sane);
                spec.hi[k] = bits_f64(&mut r, sane);
                spec.weights[k] = bits_f64(&mut r, sane).abs();
                spec.feed_forward[k] = bits_f64(&mut r, sane);
                spec.vertices[k] = [bits_f64(&mut r, sane), bits_f64(&mut r, sane)];
            }
            spec.vertex_count = small(&mut r, 12);
            spec.reserved = r.next_u64() as u32;
            let mut req = TaskRequest::new(TaskOp::List, 0);
            // Mostly a known op, so that raw specs reach the task checks too.
            req.op = if r.u() < 0.8 { 1 + (r.next_u64() % 4) as u32 } else { r.next_u64() as u32 };
            req.update = r.next_u64() as u32;
            req.owner = if sane { [0, 5, 7, 8][(r.next_u64() % 4) as usize] } else { r.next_u64() };
            req.task = small(&mut r, 40);
            req.reserved = r.next_u64() as u32;
            req.spec = spec;
            let full = r.next_u64().is_multiple_of(10);
            let resp = b.handle(&req, &mut |_| !full);
            let code = ResultCode::from_u32(resp.code);
            assert!(code.is_some(), "case {case}: unknown code {}", resp.code);
            if code == Some(ResultCode::Ok) && req.op == TaskOp::Push as u32 {
                assert!((resp.task as usize) < b.slots.len(), "case {case}: id {}", resp.task);
            }
            *codes.entry(resp.code).or_default() += 1;
            let list = b.list();
            let used = b.slots.iter().flatten().count();
            assert_eq!(list.count as usize, used, "case {case}");
            assert!(b.slots[0].as_ref().is_some_and(|s| s.owner == 0), "the configured task stays");
            // Now and then, everything of one owner goes (a client gone) and the book empties.
            if case.is_multiple_of(997) {
                let mut expired = Vec::new();
                b.set_alive(vec![]);
                let t = Instant::now();
                b.expire(t, Duration::ZERO, &mut |_| true, &mut expired);
                b.set_alive(vec![7]);
            }
        }
        eprintln!("{n} task requests, result codes: {codes:?}");
        assert!(codes.len() >= 8, "too few distinct outcomes: {codes:?}");
    }
}
