//! `imarl view --run DIR`: a terminal view of a running town (ratatui). It
//! only subscribes (frames, status, the viewers' ground truth), so attaching
//! or detaching never disturbs the run. The same drawing renders one frame
//! to text (`--snapshot FILE`), from a live run or from a recording.

use super::cdr::{self, Wire};
use anyhow::{Context, Result};
use iceoryx2::port::subscriber::Subscriber;
use imarl_core::report::{ProcessEntry, Processes};
use imarl_core::spec::RunSpec;
use imarl_ipc::channels::Kind;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, qos, Svc};
use imarl_schemas::{services, Frame, Status, Truth, WireGoal};
use imarl_sim::{RobotId, RobotSet, Scene, TargetKind};
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Borders, Paragraph, Widget, Wrap};
use ratatui::Terminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// One child of the run as `processes.json` lists it, with its memory.
#[derive(Debug, Clone)]
pub struct ProcessRow {
    /// The child.
    pub process: ProcessEntry,
    /// Resident memory (`VmRSS`), kB, when the process is alive.
    pub rss_kb: Option<u64>,
}

/// Resident memory of a process in kB (`/proc/<pid>/status` VmRSS).
pub fn rss_kb(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// The children of a run (`DIR/processes.json`) with their resident memory.
pub fn processes(dir: &Path) -> Vec<ProcessRow> {
    Processes::children_of(dir)
        .into_iter()
        .map(|process| ProcessRow {
            rss_kb: rss_kb(process.pid),
            process,
        })
        .collect()
}

/// Everything one frame of the view shows.
#[derive(Debug, Clone)]
pub struct ViewState {
    /// The town.
    pub scene: Scene,
    /// A title (scene, mode, policy).
    pub title: String,
    /// The latest world frame.
    pub frame: Option<Frame>,
    /// The latest simulator status.
    pub status: Option<Status>,
    /// The latest ground truth (EVALUATION SIDE).
    pub truth: Option<Truth>,
    /// World ticks per second, measured by the viewer.
    pub tick_rate: Option<f64>,
    /// The run's processes.
    pub processes: Vec<ProcessRow>,
}

impl ViewState {
    /// An empty view of a run.
    pub fn new(spec: &RunSpec) -> Result<ViewState> {
        let scene = Scene::load(&spec.scene).with_context(|| format!("scene {}", spec.scene))?;
        Ok(ViewState {
            title: format!(
                "{} · {:?} · {:?} · {} robots",
                scene.name, spec.mode, spec.policy, spec.agents
            )
            .to_lowercase(),
            scene,
            frame: None,
            status: None,
            truth: None,
            tick_rate: None,
            processes: Vec::new(),
        })
    }

    /// The view at the end of a recording: its last frame, status and truth.
    pub fn from_recording(bytes: &[u8]) -> Result<ViewState> {
        let spec = super::replay::recorded_spec(bytes)?;
        let mut st = ViewState::new(&spec)?;
        let mut kinds = std::collections::BTreeMap::new();
        for m in mcap::MessageStream::new(bytes)? {
            let m = m?;
            let kind = match kinds.entry(m.channel.id) {
                std::collections::btree_map::Entry::Occupied(k) => *k.get(),
                std::collections::btree_map::Entry::Vacant(slot) => {
                    *slot.insert(cdr::kind_of_channel(&m.channel)?)
                }
            };
            match kind {
                Kind::Frame => st.frame = Some(cdr::decode(&m.data)?),
                Kind::Status => st.status = Some(cdr::decode(&m.data)?),
                Kind::Truth => st.truth = Some(cdr::decode(&m.data)?),
                _ => {}
            }
        }
        Ok(st)
    }

    fn target_label(&self, id: u32) -> String {
        match self.scene.targets.get(id as usize) {
            Some(t) => {
                let k = match t.kind {
                    TargetKind::Building => 'B',
                    TargetKind::Entrance => 'E',
                    TargetKind::Crossroad => 'X',
                };
                format!("{k}{} {}", self.kind_index(id), t.name)
            }
            None => format!("target {id}?"),
        }
    }

    /// The index of a target among the targets of its kind (B0, B1, …).
    fn kind_index(&self, id: u32) -> usize {
        let Some(t) = self.scene.targets.get(id as usize) else {
            return 0;
        };
        self.scene.targets[..id as usize]
            .iter()
            .filter(|o| o.kind == t.kind)
            .count()
    }

    fn goal_label(&self, g: WireGoal) -> String {
        match imarl_schemas::GoalKind::from_wire(g.kind) {
            Some(imarl_schemas::GoalKind::None) => "hover (no goal)".into(),
            Some(imarl_schemas::GoalKind::Monitor) => {
                format!("monitor {}", self.target_label(g.id))
            }
            Some(imarl_schemas::GoalKind::Track) => format!("track human {}", g.id),
            None => format!("goal kind {}?", g.kind),
        }
    }
}

/// The map: roads, targets, camera discs, robots and (ground truth) humans.
struct MapWidget<'a>(&'a ViewState);

impl Widget for MapWidget<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let st = self.0;
        let scene = &st.scene;
        if area.width < 2 || area.height < 2 {
            return;
        }
        let (w, h) = (area.width as f32, area.height as f32);
        let cell = |x: f32, y: f32| -> Option<(u16, u16)> {
            let cx = (x / scene.width * (w - 1.0)).round();
            let cy = ((1.0 - y / scene.height) * (h - 1.0)).round();
            (cx >= 0.0 && cy >= 0.0 && cx < w && cy < h)
                .then(|| (area.x + cx as u16, area.y + cy as u16))
        };
        let put = |x: f32, y: f32, s: &str, style: Style, buf: &mut Buffer| {
            if let Some((cx, cy)) = cell(x, y) {
                buf.set_stringn(cx, cy, s, (area.right() - cx) as usize, style);
            }
        };
        let dim = Style::default().fg(Color::DarkGray);
        for &(a, b) in scene.roads.roads() {
            let (pa, pb) = (scene.roads.position(a), scene.roads.position(b));
            let steps = ((pb - pa).norm() / scene.width * w * 2.0).ceil().max(1.0) as usize;
            for i in 0..=steps {
                let p = pa + (pb - pa) * (i as f32 / steps as f32);
                put(p.x, p.y, "·", dim, buf);
            }
        }
        if let Some(frame) = &st.frame {
            let r = scene.camera_radius;
            let disc = Style::default().fg(Color::Cyan);
            for pose in frame.robots[..frame.count as usize].iter() {
                let n = 24;
                for i in 0..n {
                    let a = i as f32 / n as f32 * std::f32::consts::TAU;
                    put(pose.x + r * a.cos(), pose.y + r * a.sin(), "˙", disc, buf);
                }
            }
        }
        for t in &scene.targets {
            let (label, style) = match t.kind {
                TargetKind::Building => (
                    format!("B{}", st.kind_index(t.id.0 as u32)),
                    Style::default()
                        .fg(Color::Yellow)
                        .add_modifier(Modifier::BOLD),
                ),
                TargetKind::Entrance => (
                    format!("E{}", st.kind_index(t.id.0 as u32)),
                    Style::default().fg(Color::Green),
                ),
                TargetKind::Crossroad => ("+".to_string(), dim),
            };
            put(t.pos.x, t.pos.y, &label, style, buf);
        }
        if let Some(truth) = &st.truth {
            let style = Style::default().fg(Color::Magenta);
            for hm in truth.humans[..truth.count as usize].iter() {
                put(hm.x, hm.y, "h", style, buf);
            }
        }
        if let Some(frame) = &st.frame {
            let style = Style::default()
                .fg(Color::White)
                .bg(Color::Blue)
                .add_modifier(Modifier::BOLD);
            for pose in frame.robots[..frame.count as usize].iter() {
                put(pose.x, pose.y, &format!("R{}", pose.robot), style, buf);
            }
        }
    }
}

fn panel_lines(st: &ViewState) -> Vec<Line<'static>> {
    let mut lines = Vec::new();
    let head = Style::default().add_modifier(Modifier::BOLD);
    match &st.status {
        Some(s) => {
            let rate = if s.entered > 0 {
                format!("{:.1} %", 100.0 * s.captured as f64 / s.entered as f64)
            } else {
                "–".into()
            };
            lines.push(Line::styled(
                format!(
                    "tick {}  epoch {}{}",
                    s.tick,
                    s.epoch,
                    if s.finished == 1 { "  FINISHED" } else { "" }
                ),
                head,
            ));
            lines.push(Line::from(format!(
                "capture rate {rate}  ({} of {} entries)",
                s.captured, s.entered
            )));
            lines.push(Line::from(format!("reward iterations {}", s.iterations)));
        }
        None => lines.push(Line::from("waiting for the simulator's status…")),
    }
    lines.push(Line::from(match st.tick_rate {
        Some(r) => format!("tick rate {r:.0} ticks/s"),
        None => "tick rate –".to_string(),
    }));
    lines.push(Line::from(""));
    lines.push(Line::styled("robots (goal)", head));
    if let Some(s) = &st.status {
        for r in 0..s.robots as usize {
            let live = RobotSet::from_words(s.live).contains(RobotId(r as u16));
            let live = if live { "live" } else { "DOWN" };
            lines.push(Line::from(format!(
                " R{r} {live}  {}",
                st.goal_label(s.goals[r])
            )));
        }
    }
    lines.push(Line::from(""));
    match &st.truth {
        Some(t) => {
            lines.push(Line::styled(
                format!("humans: {} (GROUND TRUTH, evaluation side)", t.count),
                Style::default()
                    .fg(Color::Magenta)
                    .add_modifier(Modifier::BOLD),
            ));
            for hm in t.humans[..t.count as usize].iter().take(8) {
                lines.push(Line::from(format!(
                    " h{} → {}",
                    hm.human,
                    st.target_label(hm.goal_target)
                )));
            }
            if t.count > 8 {
                lines.push(Line::from(format!(" … {} more", t.count - 8)));
            }
        }
        None => lines.push(Line::from("humans: no ground truth received")),
    }
    if !st.processes.is_empty() {
        lines.push(Line::from(""));
        lines.push(Line::styled("processes   pid  restarts  memory", head));
        for p in &st.processes {
            let who = match p.process.robot {
                Some(r) => format!("agent {r}"),
                None => p.process.role.to_string(),
            };
            let rss = p.rss_kb.map_or("gone".to_string(), |kb| {
                format!("{:.1} MB", kb as f64 / 1024.0)
            });
            lines.push(Line::from(format!(
                " {who:<8} {:>6}  {:>8}  {rss}",
                p.process.pid, p.process.restarts
            )));
        }
    }
    lines
}

/// Draws one frame of the view.
pub fn render(f: &mut ratatui::Frame, st: &ViewState) {
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([Constraint::Min(3), Constraint::Length(1)])
        .split(f.area());
    let cols = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(60), Constraint::Percentage(40)])
        .split(rows[0]);
    let map_block = Block::default()
        .borders(Borders::ALL)
        .title(format!(" imarl view · {} ", st.title));
    let inner = map_block.inner(cols[0]);
    f.render_widget(map_block, cols[0]);
    f.render_widget(MapWidget(st), inner);
    let panel = Paragraph::new(panel_lines(st))
        .block(Block::default().borders(Borders::ALL).title(" run "))
        .wrap(Wrap { trim: false });
    f.render_widget(panel, cols[1]);
    f.render_widget(
        Paragraph::new(
            "R robot (˙ camera disc)  B building  E entrance  + crossroad  h human (truth)   q quit",
        ),
        rows[1],
    );
}

/// Renders one frame to text, `width` × `height` cells, one line per row.
pub fn render_text(st: &ViewState, width: u16, height: u16) -> Result<String> {
    let mut terminal = Terminal::new(TestBackend::new(width, height))?;
    terminal.draw(|f| render(f, st))?;
    let buf = terminal.backend().buffer();
    let mut out = String::new();
    for y in 0..buf.area.height {
        let mut line = String::new();
        for x in 0..buf.area.width {
            line.push_str(buf[(x, y)].symbol());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    Ok(out)
}

struct Live {
    frame: Subscriber<Svc, Frame, ()>,
    status: Subscriber<Svc, Status, ()>,
    truth: Subscriber<Svc, Truth, ()>,
    rate_from: Option<(Instant, u64)>,
}

impl Live {
    fn attach(spec: &RunSpec, node: &iceoryx2::node::Node<Svc>) -> Result<Live> {
        let ipc = &spec.ipc;
        let n = spec.agents;
        Ok(Live {
            frame: ipc::subscriber(ipc, node, services::FRAME, qos::frame(n))?,
            status: ipc::subscriber(ipc, node, services::STATUS, qos::status(n))?,
            truth: ipc::subscriber(ipc, node, services::TRUTH, imarl_ipc::qos::truth())?,
            rate_from: None,
        })
    }

    fn poll(&mut self, st: &mut ViewState, dir: &Path) -> Result<()> {
        fn latest<T: Wire>(s: &Subscriber<Svc, T, ()>) -> Result<Option<T>> {
            let mut last = None;
            while let Some(x) = s.receive().context("cannot receive from the run")? {
                last = Some(*x.payload());
            }
            Ok(last)
        }
        if let Some(f) = latest(&self.frame)? {
            let now = Instant::now();
            match self.rate_from {
                Some((t0, k0)) if now.duration_since(t0) > Duration::from_millis(500) => {
                    let dt = now.duration_since(t0).as_secs_f64();
                    st.tick_rate = Some(f.tick.saturating_sub(k0) as f64 / dt);
                    self.rate_from = Some((now, f.tick));
                }
                None => self.rate_from = Some((now, f.tick)),
                _ => {}
            }
            st.frame = Some(f);
        }
        if let Some(s) = latest(&self.status)? {
            st.status = Some(s);
        }
        if let Some(t) = latest(&self.truth)? {
            st.truth = Some(t);
        }
        st.processes = processes(dir);
        Ok(())
    }
}

/// `imarl view`: live in the terminal until `q`, or (with `snapshot`) one
/// frame written as text. `recording`: show the end of a recording instead.
pub fn run(
    dir: Option<&Path>,
    recording: Option<&Path>,
    snapshot: Option<&Path>,
    size: (u16, u16),
) -> Result<()> {
    if let Some(file) = recording {
        let bytes =
            std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
        let st = ViewState::from_recording(&bytes)?;
        return write_or_show(&st, snapshot, size);
    }
    let dir = dir.unwrap_or(Path::new("runs/train"));
    let spec = RunSpec::load(dir)?;
    super::check_running(&spec, dir)?;
    let node = spec.ipc.node(&format!("viewer-{}", std::process::id()))?;
    let mut live = Live::attach(&spec, &node)?;
    let mut st = ViewState::new(&spec)?;
    if let Some(out) = snapshot {
        let deadline = Instant::now() + Duration::from_secs(5);
        // The tick rate needs two frames half a second apart.
        while (st.frame.is_none() || st.status.is_none() || st.tick_rate.is_none())
            && Instant::now() < deadline
            && st.status.is_none_or(|s| s.finished != 1)
        {
            live.poll(&mut st, dir)?;
            if node.wait(Duration::from_millis(20)).is_err() {
                break;
            }
        }
        return write_or_show(&st, Some(out), size);
    }
    let mut terminal = ratatui::init();
    let result = (|| -> Result<()> {
        use ratatui::crossterm::event::{self, Event, KeyCode};
        loop {
            // A run that ended under the viewer: keep showing its last state.
            live.poll(&mut st, dir).ok();
            terminal.draw(|f| render(f, &st))?;
            if event::poll(Duration::from_millis(100))? {
                if let Event::Key(k) = event::read()? {
                    if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) {
                        return Ok(());
                    }
                }
            }
        }
    })();
    ratatui::restore();
    result
}

fn write_or_show(st: &ViewState, snapshot: Option<&Path>, size: (u16, u16)) -> Result<()> {
    let text = render_text(st, size.0, size.1)?;
    match snapshot {
        Some(p) if p != Path::new("-") => {
            std::fs::write(p, &text).with_context(|| format!("cannot write {}", p.display()))?
        }
        _ => print!("{text}"),
    }
    Ok(())
}

/// Where `imarl view` looks without `--run`.
pub fn default_run_dir() -> PathBuf {
    PathBuf::from("runs/train")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn codec_goal(kind: imarl_schemas::GoalKind, id: u32) -> WireGoal {
        WireGoal {
            kind: kind.wire(),
            id,
        }
    }
    use imarl_schemas::{HumanTruthWire, RobotPose};

    #[test]
    fn a_constructed_state_renders_its_robots_goals_and_truth() {
        let scene = Scene::load("training").unwrap();
        let mut frame = Frame {
            tick: 42,
            count: 2,
            ..Frame::default()
        };
        for (i, t) in scene.buildings().take(2).enumerate() {
            frame.robots[i] = RobotPose {
                robot: i as u16,
                present: 1,
                x: t.pos.x,
                y: t.pos.y,
            };
        }
        let mut status = Status {
            tick: 42,
            entered: 4,
            captured: 3,
            robots: 2,
            live: [0b01, 0],
            ..Status::default()
        };
        status.goals[0] = codec_goal(imarl_schemas::GoalKind::Monitor, 0);
        status.goals[1] = codec_goal(imarl_schemas::GoalKind::Track, 7);
        let mut truth = Truth {
            tick: 42,
            count: 1,
            ..Truth::default()
        };
        truth.humans[0] = HumanTruthWire {
            human: 7,
            goal_target: 0,
            x: scene.width / 2.0,
            y: scene.height / 2.0,
        };
        let st = ViewState {
            title: "test".into(),
            scene,
            frame: Some(frame),
            status: Some(status),
            truth: Some(truth),
            tick_rate: Some(1000.0),
            processes: Vec::new(),
        };
        let text = render_text(&st, 120, 36).unwrap();
        for needle in [
            "tick 42",
            "capture rate 75.0 %",
            "R0 live  monitor B0",
            "R1 DOWN  track human 7",
            "h7 → B0",
            "GROUND TRUTH",
            "1000 ticks/s",
        ] {
            assert!(text.contains(needle), "no {needle:?} in\n{text}");
        }
        assert_eq!(text.lines().count(), 36);
    }
}
