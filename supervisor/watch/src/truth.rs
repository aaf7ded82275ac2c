//! The simulator's side of the viewers' ground truth
//! ([`imarl_schemas::services::TRUTH`]): every tick, without a notification,
//! and only while a viewer is subscribed (recorders get it on tapes; no agent
//! ever is: agents must never read true goals).

use anyhow::{Context, Result};
use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use imarl_ipc::{self as ipc, RunIpc, Svc};
use imarl_schemas::{services, HumanTruthWire, Truth, MAX_HUMANS};
use imarl_sim::HumanTruth;

/// The simulator's ground-truth publisher (EVALUATION SIDE).
pub struct TruthPort {
    service: PortFactory<Svc, Truth, ()>,
    publisher: Publisher<Svc, Truth, ()>,
}

impl TruthPort {
    /// Opens the run's truth service and a publisher on it.
    pub fn open(ipc: &RunIpc, node: &Node<Svc>) -> Result<TruthPort> {
        let service = ipc::pubsub::<Truth>(ipc, node, services::TRUTH, imarl_ipc::qos::truth())?;
        let publisher = service
            .publisher_builder()
            .set_degradation_handler(imarl_ipc::on_degradation)
            .max_loaned_samples(2)
            .create()
            .with_context(|| format!("cannot create publisher on {}", services::TRUTH))?;
        Ok(TruthPort { service, publisher })
    }

    /// Publishes the humans of one tick when anyone watches (an unwatched
    /// run pays nothing).
    pub fn publish(
        &self,
        epoch: u32,
        tick: u64,
        humans: impl Iterator<Item = HumanTruth>,
    ) -> Result<()> {
        if self.service.dynamic_config().number_of_subscribers() == 0 {
            return Ok(());
        }
        // Written in place, valid entries only: building, memsetting and
        // copying the whole 4 kB message every tick cost a watched lockstep
        // run more than the simulator's own work for it.
        let mut sample = self.publisher.loan_uninit().context("truth")?;
        let truth = sample.payload_mut().as_mut_ptr();
        let mut count = 0u32;
        for (i, h) in humans.take(MAX_HUMANS).enumerate() {
            let entry = wire(h);
            // SAFETY: `truth` points to the loaned chunk, and i < MAX_HUMANS.
            unsafe { std::ptr::addr_of_mut!((*truth).humans[i]).write(entry) };
            count += 1;
        }
        // SAFETY: as above, the fields of the loaned chunk.
        unsafe {
            std::ptr::addr_of_mut!((*truth).epoch).write(epoch);
            std::ptr::addr_of_mut!((*truth).count).write(count);
            std::ptr::addr_of_mut!((*truth).tick).write(tick);
        }
        // SAFETY: every field is written but `humans[count..]`, which holds
        // the bytes of an earlier sample in this chunk or the zeros of fresh
        // shared memory: initialised plain integers and floats, and never read
        // (readers take `humans[..count]`).
        let sample = unsafe { sample.assume_init() };
        sample.send().context("truth")?;
        Ok(())
    }
}

/// One human of the world's truth as it travels.
pub fn wire(h: HumanTruth) -> HumanTruthWire {
    HumanTruthWire {
        human: h.id.0,
        goal_target: h.goal.0 as u32,
        x: h.pos.x,
        y: h.pos.y,
    }
}
