//! The supervisor's control of the simulator (robot down, stop), held until
//! the simulator listens: the control service keeps no history (a restarted
//! simulator must not hear old news), so a message sent before the current
//! simulator subscribed would never reach it, and a robot whose agent died
//! before the simulator started would be waited for until the wait's bound.

use anyhow::{Context, Result};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;
use imarl_core::spec::RunSpec;
use imarl_ipc::{self as ipc, qos, Svc};
use imarl_schemas::{services, Control, ControlKind};

/// Control messages on their way to the simulator.
pub(crate) struct ControlOut {
    service: PortFactory<Svc, Control, ()>,
    publisher: Publisher<Svc, Control, ()>,
    wake: Notifier<Svc>,
    pending: Vec<Control>,
}

impl ControlOut {
    pub(crate) fn open(spec: &RunSpec, node: &Node<Svc>) -> Result<ControlOut> {
        let (ipc, n) = (&spec.ipc, spec.agents);
        Ok(ControlOut {
            service: ipc::pubsub(ipc, node, services::CONTROL, qos::control(n))?,
            publisher: ipc::publisher(ipc, node, services::CONTROL, qos::control(n))?,
            wake: ipc::notifier(ipc, node, services::SIM_WAKE)?,
            pending: Vec::new(),
        })
    }

    /// Queues `kind` (about `robot`) for the simulator.
    pub(crate) fn send(&mut self, kind: ControlKind, robot: u32) {
        self.pending.push(Control {
            kind: kind.wire(),
            robot,
        });
    }

    /// Delivers what is queued once the simulator `sim_pid` (the one running
    /// now, if any) has a subscriber on control; until then it stays queued.
    pub(crate) fn flush(&mut self, sim_pid: Option<u32>) -> Result<()> {
        if self.pending.is_empty() || !sim_pid.is_some_and(|pid| self.listens(pid)) {
            return Ok(());
        }
        self.publisher
            .update_connections()
            .context("control connections")?;
        for c in self.pending.drain(..) {
            self.publisher.send_copy(c).context("control")?;
        }
        self.wake.notify().context("notify the simulator")?;
        Ok(())
    }

    /// Whether a subscriber of the process `pid` is on the control service
    /// (a recorder or a view may be too: they do not count).
    fn listens(&self, pid: u32) -> bool {
        let mut found = false;
        self.service.dynamic_config().list_subscribers(|s| {
            found = s
                .node_id
                .pid::<Svc>()
                .is_ok_and(|p| p.value() as u32 == pid);
            if found {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        found
    }
}
