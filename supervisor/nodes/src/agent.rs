//! The agent process: one robot's mind. It sleeps on its wake event and wakes
//! only when the simulator calls it (to decide, to share its sightings, to
//! catch up on policy updates, to stop) or a teammate's batch it waits for
//! arrives. On each call it drains what it slept through, feeds the agent
//! library, and publishes its sightings, its policy update and its decision.

mod cli;
pub use cli::{main, AgentArgs};

use crate::inbox::{Inbox, Interim, Verdict};
use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use imarl_agent::{Agent, Policy, Sighting};
use imarl_core::codec;
use imarl_core::engine::agent_seed;
use imarl_core::errors::bad_input;
use imarl_core::spec::{Clock, RunSpec};
use imarl_ipc::lifeline;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, qos, RunIpc, Svc};
use imarl_schemas::{
    services, AgentCall, AgentReport, CallKind, Camera, Frame, PolicySnapshot, PolicyUpdateMsg,
    ReportKind, SharedSighting, SightingBatch, MAX_SHARED, SCHEMA_VERSION,
};
use imarl_sim::{RobotId, RobotSet, Scene};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tracing::{debug, info, warn};

/// How long a lockstep decider waits for a teammate's batch before deciding
/// without it (a teammate that hangs must not hang the team).
const BATCH_TIMEOUT: Duration = Duration::from_secs(5);

struct Ports {
    frames: Subscriber<Svc, Frame, ()>,
    camera: Subscriber<Svc, Camera, ()>,
    calls: Subscriber<Svc, AgentCall, ()>,
    sightings_in: Subscriber<Svc, SightingBatch, ()>,
    sightings_out: Publisher<Svc, SightingBatch, ()>,
    updates_in: Subscriber<Svc, PolicyUpdateMsg, ()>,
    updates_out: Publisher<Svc, PolicyUpdateMsg, ()>,
    snapshot: Subscriber<Svc, PolicySnapshot, ()>,
    report: Publisher<Svc, AgentReport, ()>,
    sim_wake: Notifier<Svc>,
    team_wake: Vec<Notifier<Svc>>,
}

/// Runs robot `robot`'s agent of the run in `dir` until the simulator stops it.
/// `child`: started by the supervisor (dies with it).
pub fn run(dir: &Path, robot: usize, child: bool) -> Result<()> {
    let spec = RunSpec::load(dir)?;
    if robot >= spec.agents {
        return Err(bad_input(anyhow!(
            "robot {robot} does not exist: the run has {} robots",
            spec.agents
        )));
    }
    if child && !lifeline::tie_to_parent(spec.supervisor_pid) {
        bail!("supervisor {} is gone", spec.supervisor_pid);
    }
    let span = tracing::info_span!("agent", robot);
    let _enter = span.enter();
    let scene = Arc::new(crate::sim::load_scene(&spec)?);
    let me = RobotId(robot as u16);
    let mut agent = make_agent(dir, &spec, &scene, robot)?;
    let ipc = &spec.ipc;
    let node = ipc.node(&format!("agent-{robot}"))?;
    let ports = open_ports(ipc, &node, robot, spec.agents)?;
    let listener = ipc::listener(ipc, &node, &services::wake(robot))?;
    let waitset = WaitSetBuilder::new().create::<Svc>().context("waitset")?;
    let _guard = waitset
        .attach_notification(&listener)
        .context("waitset attach")?;

    if agent.config().policy == imarl_agent::PolicyKind::Rnn {
        imarl_core::heap::keep_freed_memory();
    }
    let resumed = resume_policy(&ports, &mut agent)?;
    record_join(dir, robot, &resumed);
    let mut mind = Mind {
        agent,
        me,
        realtime: matches!(spec.clock, Clock::Realtime { .. }),
        inbox: Inbox::new(me, spec.agents, scene, spec.window()),
        unshared: Vec::new(),
        pending: None,
    };
    send_report(&ports, me, ReportKind::Join.wire(), 0, None, 0, 0, 0)?;
    info!(pid = std::process::id(), "joined");
    let supervisor = child.then_some(spec.supervisor_pid);
    serve(&mut mind, &ports, &listener, &waitset, supervisor)?;
    leave(mind, &ports, dir, robot)
}

/// The robot's agent, made before any port: a config or an RNN file that
/// does not load is bad input, named by the run spec's field.
fn make_agent(dir: &Path, spec: &RunSpec, scene: &Arc<Scene>, robot: usize) -> Result<Agent> {
    let me = RobotId(robot as u16);
    let config = spec.agent_configs[robot].clone();
    Agent::try_new(me, scene.clone(), config, agent_seed(spec.seed, robot))
        .with_context(|| {
            format!(
                "run spec {}: agent_configs[{robot}]",
                RunSpec::path(dir).display()
            )
        })
        .map_err(bad_input)
}

/// Sleeps on the wake event and obeys every call that came, until the
/// simulator stops this agent, another agent takes the robot over, the
/// process is asked to terminate or (for a child) the supervisor is gone.
fn serve(
    mind: &mut Mind,
    ports: &Ports,
    listener: &Listener<Svc>,
    waitset: &WaitSet<Svc>,
    supervisor: Option<u32>,
) -> Result<()> {
    let mut called = false;
    loop {
        // Until the first call, push the JOIN (history) to a simulator that
        // may subscribe after us.
        let timeout = if called {
            Duration::from_secs(1)
        } else {
            ports.report.update_connections().ok();
            Duration::from_millis(10)
        };
        let result = ipc::sleep_on(waitset, listener, timeout)?;
        if matches!(
            result,
            WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
        ) {
            info!("termination requested");
            return Ok(());
        }
        if supervisor.is_some_and(|pid| !lifeline::parent_alive(pid)) {
            warn!("supervisor gone, leaving");
            return Ok(());
        }
        while let Some(verdict) = mind.next_call(ports)? {
            called = true;
            match verdict {
                Verdict::Handle { call, new_epoch } => {
                    if new_epoch {
                        // A restarted simulator resumed from a snapshot: ticks go back.
                        mind.agent.reset_history();
                    }
                    mind.handle(ports, listener, waitset, call)?;
                }
                Verdict::Stop => {
                    info!("stopped by the simulator");
                    return Ok(());
                }
                Verdict::TakenOver(owner) => {
                    info!(owner, "another agent took this robot over");
                    info!("stopped by the simulator");
                    return Ok(());
                }
                Verdict::Drop => {}
            }
        }
    }
}

/// Leaves the run: counts what arrived since the last call (bad samples
/// included), saves an RNN agent's W (it lives only here) and says LEAVE.
fn leave(mut mind: Mind, ports: &Ports, dir: &Path, robot: usize) -> Result<()> {
    mind.drain(ports).ok();
    let rejects = mind.inbox.rejects;
    if rejects.total() > 0 {
        warn!(rejected = rejects.total(), "dropped invalid samples");
    }
    imarl_core::report::record_rejects(dir, &format!("agent-{robot}"), &rejects);
    if mind.inbox.stale > 0 {
        info!(
            stale = mind.inbox.stale,
            "dropped samples of a replaced simulator"
        );
    }
    let saved = mind.agent.save_rnn();
    send_report(
        ports,
        mind.me,
        ReportKind::Leave.wire(),
        0,
        None,
        0,
        0,
        mind.inbox.epoch,
    )
    .ok();
    saved.context("cannot write the RNN's W")?;
    Ok(())
}

fn open_ports(ipc: &RunIpc, node: &Node<Svc>, robot: usize, robots: usize) -> Result<Ports> {
    // The update subscriber comes first: every update published after the
    // snapshot we read next is then in its buffer (or its history).
    let updates_in = ipc::pubsub::<PolicyUpdateMsg>(
        ipc,
        node,
        services::POLICY_UPDATE,
        qos::policy_update(robots),
    )?
    .subscriber_builder()
    .set_degradation_handler(imarl_ipc::on_degradation)
    .buffer_size(ipc::UPDATE_BUFFER)
    .create()
    .context("update subscriber")?;
    let team_wake = (0..robots)
        .map(|r| ipc::notifier(ipc, node, &services::wake(r)))
        .collect::<Result<Vec<_>>>()?;
    Ok(Ports {
        frames: ipc::subscriber(ipc, node, services::FRAME, qos::frame(robots))?,
        camera: ipc::subscriber(ipc, node, &services::camera(robot), qos::camera())?,
        calls: ipc::subscriber(ipc, node, &services::call(robot), qos::call())?,
        sightings_in: ipc::subscriber(ipc, node, services::SIGHTINGS, qos::sightings(robots))?,
        sightings_out: ipc::publisher(ipc, node, services::SIGHTINGS, qos::sightings(robots))?,
        updates_in,
        updates_out: ipc::publisher(
            ipc,
            node,
            services::POLICY_UPDATE,
            qos::policy_update(robots),
        )?,
        snapshot: ipc::subscriber(
            ipc,
            node,
            services::POLICY_SNAPSHOT,
            qos::policy_snapshot(robots),
        )?,
        report: ipc::publisher(ipc, node, services::REPORT, qos::report(robots))?,
        sim_wake: ipc::notifier(ipc, node, services::SIM_WAKE)?,
        team_wake,
    })
}

/// Appends this agent's start to `DIR/joins.jsonl`: what it resumed from, so
/// a user (and the fault tests) can see that a restarted agent did not start
/// from zero. One short line per write: appends of it never interleave.
fn record_join(dir: &Path, robot: usize, snap: &PolicySnapshot) {
    use std::io::Write;
    let line = serde_json::json!({
        "robot": robot,
        "pid": std::process::id(),
        "updates_applied": snap.updates_applied,
        "through_tick": snap.through_tick,
        "average_reward": snap.average_reward,
    });
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join("joins.jsonl"));
    if let Ok(mut f) = file {
        f.write_all(format!("{line}\n").as_bytes()).ok();
    }
}

/// Starts from the team's policy snapshot (the supervisor publishes one before
/// any agent starts, and keeps it current). Returns its `through_tick`.
fn resume_policy(ports: &Ports, agent: &mut Agent) -> Result<PolicySnapshot> {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(s) = ports.snapshot.receive()? {
            let snap = *s.payload();
            if !snap.average_reward.is_finite() || snap.theta.iter().any(|v| !v.is_finite()) {
                // Not the supervisor's (its θ is checked finite): wait for its next.
                warn!("dropped a policy snapshot holding non-finite numbers");
                continue;
            }
            let policy = Policy::from_snapshot(
                imarl_agent::Theta(snap.theta),
                snap.average_reward,
                snap.updates_applied,
                snap.through_tick,
            );
            agent.set_policy(policy);
            debug!(
                through = snap.through_tick,
                applied = snap.updates_applied,
                "policy resumed"
            );
            return Ok(snap);
        }
        if Instant::now() > deadline {
            bail!("no policy snapshot from the supervisor within 10 s");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[allow(clippy::too_many_arguments)]
fn send_report(
    ports: &Ports,
    me: RobotId,
    kind: u32,
    tick: u64,
    goal: Option<imarl_sim::Goal>,
    next: u64,
    updates: u32,
    epoch: u32,
) -> Result<()> {
    let report = AgentReport {
        schema: SCHEMA_VERSION,
        kind,
        robot: me.0 as u32,
        pid: std::process::id(),
        tick,
        goal: codec::goal_to_wire(goal),
        next_decision_tick: next,
        updates,
        epoch,
    };
    ports.report.send_copy(report).context("report")?;
    ports.sim_wake.notify().context("notify sim")?;
    Ok(())
}

/// The agent library plus what the shell keeps between calls.
struct Mind {
    agent: Agent,
    me: RobotId,
    realtime: bool,
    inbox: Inbox,
    unshared: Vec<Sighting>,
    /// A call that ended a wait for teammates' batches, to obey next.
    pending: Option<Verdict>,
}

impl Mind {
    /// The next call to obey: one a wait handed back, else the next one
    /// received, checked after draining the frames that came before it.
    fn next_call(&mut self, ports: &Ports) -> Result<Option<Verdict>> {
        if let Some(verdict) = self.pending.take() {
            return Ok(Some(verdict));
        }
        let Some(call) = ports.calls.receive().context("receive")? else {
            return Ok(None);
        };
        let call = *call.payload();
        self.drain(ports)?;
        Ok(Some(self.inbox.call(&call, std::process::id())))
    }

    /// Handles a call [`Inbox::call`] let through: takes in what it
    /// carries and shares; when it asks for a decision, waits (lockstep) for
    /// the teammates' batches, then decides.
    fn handle(
        &mut self,
        ports: &Ports,
        listener: &Listener<Svc>,
        waitset: &WaitSet<Svc>,
        call: AgentCall,
    ) -> Result<()> {
        self.absorb(ports, &call)?;
        if !call.kind.contains(CallKind::DECIDE) {
            return Ok(());
        }
        let mut sync_with = RobotSet::from_words(call.sync_with);
        sync_with.remove(self.me);
        if !self.realtime && !call.kind.contains(CallKind::REALTIME) {
            match self.await_batches(ports, listener, waitset, call.tick, sync_with)? {
                Some(still) => sync_with = still,
                None => return Ok(()),
            }
        }
        self.decide(ports, call.tick, sync_with)
    }

    /// What every call carries (the iteration count, the tick's sightings,
    /// a reward, the end of the goal), then the own sightings shared.
    fn absorb(&mut self, ports: &Ports, call: &AgentCall) -> Result<()> {
        if let Err(e) = self.agent.reached_iterations(call.iterations as u64) {
            warn!("cannot write an RNN checkpoint: {e}");
        }
        let t = call.tick;
        self.inbox.ingest(t, &mut self.agent);
        if call.rewarded != 0 {
            self.agent.receive_reward(t, call.reward);
        }
        if call.goal_ended != 0 {
            self.agent.goal_ended();
        }
        self.share(
            ports,
            t,
            call.kind.contains(CallKind::SYNC),
            RobotSet::from_words(call.deciders),
        )
    }

    /// Sleeps until the batches of tick `t` from `sync_with` are in (or a
    /// timeout passed: decides without them, loudly). The teammates still
    /// waited for (a call may say one died), or `None` when a newer call
    /// abandoned this decision; that call is then `pending`.
    fn await_batches(
        &mut self,
        ports: &Ports,
        listener: &Listener<Svc>,
        waitset: &WaitSet<Svc>,
        t: u64,
        mut sync_with: RobotSet,
    ) -> Result<Option<RobotSet>> {
        let deadline = Instant::now() + BATCH_TIMEOUT;
        while !self.inbox.have_batches(t, sync_with) {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                warn!(tick = t, "deciding without a teammate's batch");
                break;
            }
            // Sleep until a sharer wakes us (its notify is latched if it came first).
            ipc::sleep_on(waitset, listener, left)?;
            self.drain(ports)?;
            while let Some(c) = ports.calls.receive()? {
                match self
                    .inbox
                    .call_while_deciding(c.payload(), std::process::id(), t)
                {
                    // A sharer died: wait for fewer.
                    Interim::Amend(c) => {
                        sync_with = RobotSet::from_words(c.sync_with);
                        sync_with.remove(self.me);
                    }
                    Interim::Abandon(verdict) => {
                        debug!(tick = t, "decision abandoned: {verdict:?}");
                        self.pending = Some(verdict);
                        return Ok(None);
                    }
                    Interim::Ignore => {}
                }
            }
        }
        Ok(Some(sync_with))
    }

    /// Decides at tick `t` with the batches of `sync_with`, publishes the θ
    /// update the decision made (if any) and reports the goal.
    fn decide(&mut self, ports: &Ports, t: u64, sync_with: RobotSet) -> Result<()> {
        self.inbox.batches_at(t, sync_with, &mut self.agent);
        let decision = self.agent.decide(t);
        self.inbox.decided(t);
        let mut updates = 0;
        if let Some(update) = &decision.update {
            ports
                .updates_out
                .send_copy(codec::update_to_wire(update, self.inbox.epoch))
                .context("update")?;
            updates = 1;
        }
        send_report(
            ports,
            self.me,
            ReportKind::Decided.wire(),
            t,
            Some(decision.goal),
            decision.next_decision_tick,
            updates,
            self.inbox.epoch,
        )
    }

    /// Moves every received sample into the inbox, validated.
    fn drain(&mut self, ports: &Ports) -> Result<()> {
        while let Some(s) = ports.frames.receive()? {
            self.inbox.frame(s.payload());
        }
        while let Some(s) = ports.camera.receive()? {
            self.inbox.camera(s.payload());
        }
        while let Some(s) = ports.sightings_in.receive()? {
            self.inbox.batch(s.payload());
        }
        while let Some(s) = ports.updates_in.receive()? {
            if let Some(u) = self.inbox.update(s.payload()) {
                self.agent.receive_update(u);
            }
        }
        Ok(())
    }

    /// Publishes the own-camera sightings not shared yet, and wakes the
    /// deciders. Called to share (`sync`), it publishes even an empty batch:
    /// deciders wait for it, and what the agent still holds may differ from
    /// what the schedule assumed (a tracked human that just left is forgotten).
    fn share(&mut self, ports: &Ports, t: u64, sync: bool, deciders: RobotSet) -> Result<()> {
        self.unshared.clear();
        self.agent.take_unshared(t, &mut self.unshared);
        if self.unshared.is_empty() && !sync {
            return Ok(());
        }
        let sample = ports.sightings_out.loan_uninit().context("loan")?;
        let mut batch = SightingBatch {
            epoch: self.inbox.epoch,
            robot: self.me.0 as u32,
            tick: t,
            ..SightingBatch::default()
        };
        // Keep the newest when there are more than a batch holds.
        let skip = self.unshared.len().saturating_sub(MAX_SHARED);
        for (slot, s) in batch.entries.iter_mut().zip(&self.unshared[skip..]) {
            *slot = SharedSighting {
                human: s.human.0,
                tick: s.tick,
                x: s.pos.x,
                y: s.pos.y,
            };
            batch.count += 1;
        }
        sample.write_payload(batch).send().context("sightings")?;
        // `Inbox::call` keeps `deciders` within the team; `get` all the same.
        for d in deciders.iter().filter(|&d| d != self.me) {
            if let Some(wake) = ports.team_wake.get(d.index()) {
                wake.notify().ok();
            }
        }
        Ok(())
    }
}

/// Loads the run's initial policy (used by the supervisor before any agent).
pub fn initial_policy(spec: &RunSpec) -> Result<Policy> {
    match &spec.theta_in {
        None => Ok(Policy::default()),
        Some(path) => imarl_agent::checkpoint::load_policy_of(path, spec.policy)
            .with_context(|| format!("cannot load θ from {}", path.display())),
    }
}
