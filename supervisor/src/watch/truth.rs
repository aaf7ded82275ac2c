//! The simulator's side of the viewers' ground truth
//! ([`imarl_schemas::services::TRUTH`]): every tick, without a notification,
//! and only while a viewer or recorder is subscribed (nobody else ever is:
//! agents must never read true goals).

use crate::ipc::{self, RunIpc, Svc};
use anyhow::{anyhow, Result};
use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use imarl_schemas::{services, HumanTruthWire, Truth};
use imarl_sim::HumanTruth;

/// The simulator's ground-truth publisher (EVALUATION SIDE).
pub struct TruthPort {
    service: PortFactory<Svc, Truth, ()>,
    publisher: Publisher<Svc, Truth, ()>,
}

impl TruthPort {
    /// Opens the run's truth service and a publisher on it.
    pub fn open(ipc: &RunIpc, node: &Node<Svc>, robots: usize) -> Result<TruthPort> {
        let service = ipc::pubsub::<Truth>(ipc, node, services::TRUTH, super::qos_truth(robots))?;
        let publisher = service
            .publisher_builder()
            .max_loaned_samples(2)
            .create()
            .map_err(|e| anyhow!("cannot create publisher on {}: {e:?}", services::TRUTH))?;
        Ok(TruthPort { service, publisher })
    }

    /// Publishes the humans of one tick when anyone watches (a 4 kB copy a
    /// tick is not paid by an unwatched run).
    pub fn publish(
        &self,
        epoch: u32,
        tick: u64,
        humans: impl Iterator<Item = HumanTruth>,
    ) -> Result<()> {
        if self.service.dynamic_config().number_of_subscribers() == 0 {
            return Ok(());
        }
        let mut truth = Truth {
            epoch,
            tick,
            ..Truth::default()
        };
        for (slot, h) in truth.humans.iter_mut().zip(humans) {
            *slot = HumanTruthWire {
                human: h.id.0,
                goal_target: h.goal.0 as u32,
                x: h.pos.x,
                y: h.pos.y,
            };
            truth.count += 1;
        }
        self.publisher
            .send_copy(truth)
            .map_err(|e| anyhow!("truth: {e:?}"))?;
        Ok(())
    }
}
