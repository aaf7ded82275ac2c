//! How each wire type is recorded ([`crate::cdr`]): its fields in order, one
//! declaration per type, from which its ros2msg schema, its CDR encoder and
//! its decoder all come. Padding (`reserved`) is not recorded; counts travel
//! as the length of their sequence.

use crate::recorded;
use imarl_schemas::{
    AgentCall, AgentReport, Camera, Control, Frame, HumanSeen, HumanTruthWire, PolicySnapshot,
    PolicyUpdateMsg, RobotPose, SharedSighting, SightingBatch, Status, Truth, WireGoal,
};

recorded!(nested RobotPose = "RobotPose" { robot, present, x, y });
recorded!(nested HumanSeen = "HumanSeen" { human, x, y });
recorded!(nested SharedSighting = "SharedSighting" { human, tick, x, y });
recorded!(nested HumanTruthWire = "HumanTruth" { human, goal_target, x, y });
// kind: 0 none (hover), 1 monitor target `id`, 2 track human `id`.
recorded!(nested WireGoal = "WireGoal" { kind, id });

recorded!(message Frame = "Frame" { epoch, tick, robots[..count] }
    fn clock(&self) -> Option<(u32, u64)> {
        Some((self.epoch, self.tick))
    }
);

recorded!(message Camera = "Camera" { epoch, robot, tick, humans[..count] });

recorded!(message AgentCall = "AgentCall" {
    epoch, kind, tick, sync_with, deciders, reward, rewarded, goal_ended, robot, owner, iterations
});

recorded!(message AgentReport = "AgentReport" {
    schema, kind, robot, pid, tick, goal, next_decision_tick, updates, epoch
});

recorded!(message SightingBatch = "SightingBatch" { epoch, robot, tick, entries[..count] });

recorded!(message PolicyUpdateMsg = "PolicyUpdate" {
    tick, robot, epoch, alpha_delta, beta_delta, own_type, phi
});

recorded!(message PolicySnapshot = "PolicySnapshot" {
    through_tick, updates_applied, average_reward, theta
});

recorded!(message Control = "Control" { kind, robot });

recorded!(message Status = "Status" {
    epoch, finished, tick, entered, captured, iterations, live, goals[..robots]
}
    fn finished(&self) -> bool {
        self.finished == 1
    }
);

// EVALUATION SIDE: the humans' true goals.
recorded!(message Truth = "Truth" { epoch, tick, humans[..count] }
    fn clock(&self) -> Option<(u32, u64)> {
        Some((self.epoch, self.tick))
    }
);
