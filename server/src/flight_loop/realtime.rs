//! Real-time priority (SCHED_FIFO) and core pinning for the loop thread, when the OS allows.
//! What was granted is reported back to the spawner, which logs it (the loop never logs).

/// What to ask the OS for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Placement {
    /// Ask for SCHED_FIFO.
    pub realtime_priority: bool,
    /// Pin to this core (index into the cores the process may use); `None` does not pin.
    pub core: Option<usize>,
}

/// What the OS granted.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RealtimeOutcome {
    /// `Ok(description)` when real-time priority was set, `Err(why not)` otherwise; `None` when
    /// not asked.
    pub priority: Option<Result<String, String>>,
    /// `Ok(core)` when pinned, `Err(why not)` otherwise; `None` when not asked.
    pub pinning: Option<Result<usize, String>>,
}

/// Applies `placement` to the calling thread.
pub fn apply(placement: Placement) -> RealtimeOutcome {
    RealtimeOutcome {
        priority: placement.realtime_priority.then(set_fifo),
        pinning: placement.core.map(pin),
    }
}

#[cfg(target_os = "linux")]
fn set_fifo() -> Result<String, String> {
    use thread_priority::unix::{
        RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    use thread_priority::{ThreadPriority, ThreadPriorityValue};
    let value = ThreadPriorityValue::try_from(80_u8).map_err(|e| format!("{e:?}"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map(|()| "SCHED_FIFO".to_owned())
    .map_err(|e| format!("{e:?} (needs CAP_SYS_NICE or an rtprio limit)"))
}

#[cfg(not(target_os = "linux"))]
fn set_fifo() -> Result<String, String> {
    Err("real-time priority is implemented for Linux only".to_owned())
}

fn pin(core: usize) -> Result<usize, String> {
    let cores = core_affinity::get_core_ids().ok_or("the OS does not list the cores")?;
    let id = cores.get(core).copied().ok_or_else(|| {
        format!(
            "core {core} does not exist (this process may use {})",
            cores.len()
        )
    })?;
    if core_affinity::set_for_current(id) {
        Ok(id.id)
    } else {
        Err(format!("the OS refused to pin to core {}", id.id))
    }
}

/// The index of the last core this process may use (where the loop goes by default).
#[must_use]
pub fn last_core() -> Option<usize> {
    core_affinity::get_core_ids().and_then(|c| c.len().checked_sub(1))
}
