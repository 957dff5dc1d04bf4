//! The session's link to the running stack, over zenoh like any other node: it
//! prompts the station (`study/prompt`, on each change and every second), changes the
//! planner's layout and condition live (`planner/config/change`), homes the arm
//! (`robot/home`), starts each interaction (`planner/reset`), and watches the arm's
//! position (`robot/state`), the operator's commands (`operator/command`, to count
//! the pushed ones of the station the planner follows) and the planner's status; and
//! records what it hears during a reach into that reach's bag.

use super::bag::{ReachBag, followed_stream, pushed};
use super::stack::Stack;
use anyhow::{Context, Result};
use convey_math::Vector;
use convey_node::{ZenohArgs, query};
use convey_protocol::hold::HoldRequest;
use convey_protocol::keys::{Keys, Node, RobotId};
use convey_protocol::prompt::{StudyPrompt, StudyReady};
use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::{OperatorCommand, RobotState};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// A robot state older than this is not where the arm is.
const FRESH: Duration = Duration::from_millis(500);

/// How long the arm may take to get home.
const HOMING: Duration = Duration::from_secs(60);

/// How long the planner and the executor may take to answer anything else.
const ANSWER: Duration = Duration::from_secs(10);

type Latest<T> = Arc<Mutex<Option<(T, Instant)>>>;

static BAD_READY: convey_node::RateLimitedWarning =
    convey_node::RateLimitedWarning::new("study/ready ignored", Duration::from_secs(5));

/// No station followed.
const NOBODY: u64 = u64::MAX;

fn zenoh_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// The open link (see the module).
pub struct Live {
    session: zenoh::Session,
    keys: Keys,
    prompt: Arc<Mutex<StudyPrompt>>,
    prompt_publisher: Arc<zenoh::pubsub::Publisher<'static>>,
    position: Latest<Vector>,
    status: Latest<PlannerStatus>,
    pushes: Arc<AtomicU64>,
    /// The latest ready answer heard.
    ready: Arc<Mutex<Option<StudyReady>>>,
    /// The bag of the reach under way, if one is.
    bag: Arc<Mutex<Option<Arc<ReachBag>>>>,
    stop_prompting: Arc<AtomicBool>,
    started: Instant,
    prompter: Option<std::thread::JoinHandle<()>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Live {
    /// Opens the session and starts watching and prompting.
    pub fn connect(zenoh: &ZenohArgs, robot: &RobotId) -> Result<Live> {
        let keys = Keys::new(robot);
        let session = zenoh::open(zenoh.to_tool_config()?)
            .wait()
            .map_err(zenoh_error)
            .context("opening the zenoh session")?;
        let bag: Arc<Mutex<Option<Arc<ReachBag>>>> = Arc::default();
        let position: Latest<Vector> = Arc::default();
        let slot = position.clone();
        let robot_sub = session
            .declare_subscriber(keys.robot_state())
            .callback(move |sample| {
                if let Ok(state) = RobotState::decode(&sample.payload().to_bytes())
                    && let Ok(mut s) = slot.lock()
                {
                    *s = Some((Vector::from(state.position), Instant::now()));
                }
            })
            .wait()
            .map_err(zenoh_error)?;
        // The station the planner follows: only its pushes count (a second station's
        // are ignored by the planner, and so here).
        let following = Arc::new(AtomicU64::new(NOBODY));
        let status: Latest<PlannerStatus> = Arc::default();
        let (slot, followed, recording) = (status.clone(), following.clone(), bag.clone());
        let status_sub = session
            .declare_subscriber(keys.planner_status())
            .callback(move |sample| {
                let payload = sample.payload().to_bytes();
                if let Ok(s) = PlannerStatus::decode(&payload) {
                    if let Some(bag) = recording.lock().ok().and_then(|b| b.clone()) {
                        bag.status(&payload, s.stamp_ns);
                    }
                    let stream = followed_stream(&s).map_or(NOBODY, u64::from);
                    followed.store(stream, Ordering::Relaxed);
                    if let Ok(mut slot) = slot.lock() {
                        *slot = Some((s, Instant::now()));
                    }
                }
            })
            .wait()
            .map_err(zenoh_error)?;
        let pushes = Arc::new(AtomicU64::new(0));
        let (count, followed, recording) = (pushes.clone(), following.clone(), bag.clone());
        let command_sub = session
            .declare_subscriber(keys.operator_command())
            .callback(move |sample| {
                let Ok(c) = OperatorCommand::decode(&sample.payload().to_bytes()) else {
                    return;
                };
                if let Some(bag) = recording.lock().ok().and_then(|b| b.clone()) {
                    bag.command(&c);
                }
                if u64::from(c.header.stream_id) == followed.load(Ordering::Relaxed) && pushed(&c) {
                    count.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(zenoh_error)?;
        let ready: Arc<Mutex<Option<StudyReady>>> = Arc::default();
        let slot = ready.clone();
        let ready_sub = session
            .declare_subscriber(keys.study_ready())
            .callback(
                move |sample| match StudyReady::decode(&sample.payload().to_bytes()) {
                    Ok(answer) => {
                        if let Ok(mut s) = slot.lock() {
                            *s = Some(answer);
                        }
                    }
                    Err(e) => BAD_READY.warn(&e),
                },
            )
            .wait()
            .map_err(zenoh_error)?;
        let prompt_publisher = Arc::new(
            session
                .declare_publisher(keys.study_prompt())
                .wait()
                .map_err(zenoh_error)?,
        );
        let prompt = Arc::new(Mutex::new(StudyPrompt::default()));
        let stop_prompting = Arc::new(AtomicBool::new(false));
        let (p, publisher, stop) = (
            prompt.clone(),
            prompt_publisher.clone(),
            stop_prompting.clone(),
        );
        let prompter = std::thread::Builder::new()
            .name("prompt".into())
            .spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let text = p.lock().ok().filter(|p| p.step > 0).map(|p| p.encode());
                    if let Some(text) = text
                        && let Err(e) = publisher.put(text).wait()
                    {
                        tracing::warn!("prompt not published: {e}");
                    }
                    std::thread::sleep(Duration::from_secs(1));
                }
            })
            .context("starting the prompt thread")?;
        Ok(Live {
            session,
            keys,
            prompt,
            prompt_publisher,
            position,
            status,
            pushes,
            ready,
            bag,
            stop_prompting,
            started: Instant::now(),
            prompter: Some(prompter),
            _subscribers: vec![robot_sub, status_sub, command_sub, ready_sub],
        })
    }

    fn ask(
        &self,
        node: Node,
        key: &str,
        payload: Option<&str>,
        timeout: Duration,
    ) -> Result<String> {
        Ok(query::ask(
            &self.session,
            &self.keys,
            node,
            key,
            payload,
            timeout,
        )?)
    }
}

impl Stack for Live {
    /// Shows `prompt` at the station now, and every second until the next.
    fn prompt(&self, prompt: StudyPrompt) -> Result<()> {
        let text = prompt.encode();
        if let Some(bag) = self.bag.lock().ok().and_then(|b| b.clone()) {
            bag.prompt(&text);
        }
        // A step is answered ready after it is shown, never by an earlier press: the
        // answer is forgotten before the step can be seen (the prompter thread may
        // publish it as soon as it is in place).
        if let Ok(mut r) = self.ready.lock() {
            *r = None;
        }
        if let Ok(mut p) = self.prompt.lock() {
            *p = prompt;
        }
        self.prompt_publisher
            .put(text)
            .wait()
            .map_err(zenoh_error)
            .context("publishing the prompt")
    }

    /// The planner's configuration as it replies it.
    fn planner_config(&self, timeout: Duration) -> Result<serde_json::Value> {
        let text = self
            .ask(Node::Planner, &self.keys.planner_config(), None, timeout)
            .context("reading the planner's configuration")?;
        serde_json::from_str(&text).context("the planner's configuration is not JSON")
    }

    /// Changes the planner's configuration live (a JSON request).
    fn change(&self, request: &serde_json::Value) -> Result<()> {
        self.ask(
            Node::Planner,
            &self.keys.planner_config_change(),
            Some(&request.to_string()),
            ANSWER,
        )
        .context("changing the planner's layout and condition")?;
        Ok(())
    }

    /// Sends the arm home and waits until a fresh state says it is there (within
    /// 1 cm of `home` if given).
    fn home(&self, home: Option<&Vector>) -> Result<Vector> {
        self.ask(Node::Robot, &self.keys.robot_home(), None, HOMING)
            .context("homing the arm")?;
        let since = Instant::now();
        loop {
            if let Some(at) = self.position()
                && home.is_none_or(|h| at.distance(h) <= 0.01)
            {
                return Ok(at);
            }
            anyhow::ensure!(
                since.elapsed() < ANSWER,
                "the arm answered that it is home, but its state does not say so"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Starts a new interaction: the planner's belief back to its prior.
    fn reset(&self) -> Result<()> {
        self.ask(Node::Planner, &self.keys.planner_reset(), None, ANSWER)
            .context("starting a new interaction (planner/reset)")?;
        Ok(())
    }

    /// Whether the participant answered `step` ready (the current prompt's participant).
    fn ready(&self, step: u32) -> Option<String> {
        let prompt = self.prompt.lock().ok()?;
        let answer = self.ready.lock().ok().and_then(|r| r.clone())?;
        (prompt.step == step && answer.answers(&prompt)).then_some(answer.input)
    }

    /// Holds the arm (`robot/hold`) or lets it move again.
    fn hold(&self, reason: Option<&str>) -> Result<()> {
        let request = HoldRequest {
            hold: reason.is_some(),
            reason: reason.unwrap_or_default().to_string(),
        };
        self.ask(
            Node::Robot,
            &self.keys.robot_hold(),
            Some(&request.encode()),
            ANSWER,
        )
        .context(if request.hold {
            "holding the arm at rest (robot/hold)"
        } else {
            "letting the arm move (robot/hold)"
        })?;
        Ok(())
    }

    /// Waits up to `timeout` for an operator station to be up: a reach prompted to
    /// nobody would be recorded as failed.
    fn station_up(&self, timeout: Duration) -> Result<()> {
        query::wait_for_peer(&self.session, &self.keys, Node::Operator, timeout).context(
            "no operator station: start one (convey-operator run --input gamepad, or \
             --input model:KIND) before the participant's next reach",
        )?;
        Ok(())
    }

    /// Where the arm is, from a fresh state.
    fn position(&self) -> Option<Vector> {
        let slot = self.position.lock().ok()?;
        let (at, when) = slot.as_ref()?;
        (when.elapsed() < FRESH).then_some(*at)
    }

    /// Records what is heard into `bag` from now on (`None`: into none); returns the
    /// bag recorded into until now.
    /// A new bag starts with the planner's latest status: which station it follows.
    fn record(&self, bag: Option<Arc<ReachBag>>) -> Option<Arc<ReachBag>> {
        if let Some(bag) = &bag
            && let Some(status) = self.status.lock().ok().and_then(|s| s.clone())
        {
            bag.status(status.0.encode().as_bytes(), status.0.stamp_ns);
        }
        let mut slot = self.bag.lock().ok()?;
        std::mem::replace(&mut *slot, bag)
    }

    /// Pushed operator commands heard so far.
    fn pushes(&self) -> u64 {
        self.pushes.load(Ordering::Relaxed)
    }

    /// The planner's latest status: its number and its belief in `task` (0 if the
    /// status does not list it).
    fn belief(&self, task: &str) -> Option<(u64, f64)> {
        let slot = self.status.lock().ok()?;
        let (status, _) = slot.as_ref()?;
        Some((status.seq, status.belief.get(task).copied().unwrap_or(0.0)))
    }

    fn written_added(&self) -> bool {
        self.status
            .lock()
            .ok()
            .and_then(|s| s.as_ref().map(|(s, _)| s.adaptation.written_added))
            .unwrap_or(false)
    }

    /// What the planner believes the task is (from its latest status).
    fn theta_star(&self) -> String {
        self.status
            .lock()
            .ok()
            .and_then(|s| s.as_ref().map(|(s, _)| s.theta_star.clone()))
            .unwrap_or_default()
    }

    fn now(&self) -> Duration {
        self.started.elapsed()
    }

    fn wait(&self, d: Duration) -> Result<()> {
        std::thread::sleep(d);
        Ok(())
    }

    fn close(self: Box<Self>) {
        let mut live = *self;
        live.stop_prompting.store(true, Ordering::Relaxed);
        if let Some(t) = live.prompter.take() {
            let _ = t.join();
        }
        // Undeclared before the session closes, so that no sample still on its way
        // arrives for a subscription already gone (zenoh logs that as an error).
        for s in std::mem::take(&mut live._subscribers) {
            let _ = s.undeclare().wait();
        }
        let _ = live.session.close().wait();
    }
}
