//! What the simulator shows the world outside the run, as one interface:
//! viewers' ground truth and recorders' tapes (EVALUATION SIDE: no agent
//! reads any of it). The simulator's loop calls a [`Tap`] at fixed points of
//! a tick and knows nothing else of recording; `imarl-watch` implements it.

use anyhow::Result;
use iceoryx2::node::Node;
use imarl_core::isolation::RunIpc;
use imarl_core::report::WorldEnd;
use imarl_ipc::Svc;
use imarl_schemas::{AgentCall, Camera, Frame, Status};
use imarl_sim::World;

/// The simulator's tap, called in this order each tick: [`Tap::before_tick`],
/// then [`Tap::frame`] and [`Tap::camera`] while [`Tap::watched`], then
/// [`Tap::end_tick`]; [`Tap::status`] and [`Tap::call`] whenever those are
/// sent; [`Tap::settle`], [`Tap::flush`] and [`Tap::finish`] once at the end.
pub trait Tap {
    /// Before tick `tick` is published: may hold the simulator back while a
    /// recorded run's recorder lags.
    fn before_tick(&mut self, epoch: u32, tick: u64) -> Result<()>;
    /// Whether anyone records now (the simulator packs nothing otherwise).
    fn watched(&mut self) -> bool;
    /// The tick's frame, as sent.
    fn frame(&mut self, epoch: u32, frame: &Frame) -> Result<()>;
    /// One robot's camera, as sent.
    fn camera(&mut self, epoch: u32, camera: &Camera) -> Result<()>;
    /// The tick's end: the world's ground truth, for viewers and recorders.
    fn end_tick(&mut self, epoch: u32, world: &World, realtime: bool) -> Result<()>;
    /// A status, as sent.
    fn status(&mut self, status: &Status) -> Result<()>;
    /// A call to an agent, as sent.
    fn call(&mut self, call: &AgentCall) -> Result<()>;
    /// The world has ended at `tick`, before the agents are stopped: hand
    /// over what is held back, and let a recorded run's recorder catch up
    /// while every process of the run still lives.
    fn settle(&mut self, epoch: u32, tick: u64) -> Result<()>;
    /// The run ends: hand over whatever is held back.
    fn flush(&mut self) -> Result<()>;
    /// What the tap has to say in `world.json` (how long it held the run).
    fn finish(&self, end: &mut WorldEnd);
}

/// Opens the tap of a simulator with `robots` robots on its node.
pub type OpenTap = fn(&RunIpc, &Node<Svc>, usize) -> Result<Box<dyn Tap>>;
