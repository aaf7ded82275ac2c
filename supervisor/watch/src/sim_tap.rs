//! The simulator's [`Tap`]: viewers' ground truth every tick, tapes for
//! recorders while one is attached, and the gate that holds a recorded run
//! back while its recorder lags.

use crate::gate::Gate;
use crate::tape::TapePort;
use crate::truth::{self, TruthPort};
use anyhow::Result;
use iceoryx2::node::Node;
use imarl_core::isolation::RunIpc;
use imarl_core::report::WorldEnd;
use imarl_ipc::Svc;
use imarl_nodes::tap::Tap;
use imarl_schemas::{AgentCall, Camera, Frame, Status};
use imarl_sim::World;

/// The ports behind the tap.
pub struct SimTap {
    truth: TruthPort,
    tape: TapePort,
    /// `None`: the run is not recorded.
    gate: Option<Gate>,
    /// Whether this tick is taped, asked once a tick so a tape holds whole ticks.
    taped: bool,
}

/// Opens a simulator's tap ([`imarl_nodes::tap::OpenTap`]).
pub fn open(ipc: &RunIpc, node: &Node<Svc>, _robots: usize) -> Result<Box<dyn Tap>> {
    Ok(Box::new(SimTap {
        truth: TruthPort::open(ipc, node)?,
        tape: TapePort::open(ipc, node)?,
        gate: Gate::open(ipc, node)?,
        taped: false,
    }))
}

impl Tap for SimTap {
    fn before_tick(&mut self, epoch: u32, tick: u64) -> Result<()> {
        match &mut self.gate {
            Some(gate) => gate.hold(epoch, tick, self.tape.sent),
            None => Ok(()),
        }
    }

    fn watched(&mut self) -> bool {
        self.taped = self.tape.watched();
        self.taped
    }

    fn frame(&mut self, epoch: u32, frame: &Frame) -> Result<()> {
        self.tape.packer(epoch)?.frame(frame);
        Ok(())
    }

    fn camera(&mut self, epoch: u32, camera: &Camera) -> Result<()> {
        self.tape.packer(epoch)?.camera(camera);
        Ok(())
    }

    fn end_tick(&mut self, epoch: u32, world: &World, realtime: bool) -> Result<()> {
        let tick = world.tick();
        self.truth.publish(epoch, tick, world.truth_humans())?;
        if self.taped {
            let humans = world.truth_humans().map(truth::wire);
            self.tape.packer(epoch)?.truth(epoch, tick, humans);
            self.tape.end_tick(tick, realtime)?;
        }
        Ok(())
    }

    fn status(&mut self, status: &Status) -> Result<()> {
        self.tape.offer(status)
    }

    fn call(&mut self, call: &AgentCall) -> Result<()> {
        self.tape.offer(call)
    }

    fn settle(&mut self, epoch: u32, tick: u64) -> Result<()> {
        self.tape.flush()?;
        match &mut self.gate {
            Some(gate) => gate.settle(epoch, tick, self.tape.sent),
            None => Ok(()),
        }
    }

    fn flush(&mut self) -> Result<()> {
        self.tape.flush()
    }

    fn finish(&self, end: &mut WorldEnd) {
        if let Some(gate) = &self.gate {
            end.recorder_holds = Some(gate.holds);
            end.recorder_held_s = Some(gate.held.as_secs_f64());
            end.recorder_gone = Some(gate.given_up);
        }
    }
}
