//! The keyboard in the terminal (raw mode): W/S forward/back, A/D left/right, R/F
//! up/down; J/L, I/K and U/O turn the tool (the rotation axes a pad's right stick x,
//! D-pad up/down and D-pad right/left drive: yaw, pitch, roll with the default
//! mapping); + and − step the speed scale, H homes the arm, N starts a new
//! interaction (the belief back to the prior), Q or Esc quits. The deadman is "a movement key is held".
//!
//! Where the terminal reports key releases (the kitty keyboard protocol: kitty, foot,
//! WezTerm, Ghostty, Alacritty ≥ 0.13; crossterm asks for it), a key is held from its
//! press to its release, and keys combine (diagonals). Elsewhere (xterm, GNOME
//! Terminal, tmux, the Linux console) the terminal sends a press, then after its
//! repeat delay (typically 250–660 ms) a stream of repeats, and nothing at release: a
//! key then counts as held for [`FIRST_HOLD`] after its press — longer than any usual
//! repeat delay, so the deadman does not stutter before the repeats start — and for
//! [`REPEAT_HOLD`] after each repeat. Such terminals repeat only the last key pressed,
//! so there one key moves at a time.

use super::{InputSource, Reading, Request, View};
use crate::config::DEVICE_AXES;
use crossterm::event::{
    self, Event, KeyCode, KeyEventKind, KeyModifiers, KeyboardEnhancementFlags,
    PopKeyboardEnhancementFlags, PushKeyboardEnhancementFlags,
};
use std::time::{Duration, Instant};

/// How long a key counts as held after its first press, without release reports.
pub const FIRST_HOLD: Duration = Duration::from_millis(700);
/// How long a key counts as held after each repeat, without release reports.
pub const REPEAT_HOLD: Duration = Duration::from_millis(150);

/// The key help shown on the panel.
pub const HELP: &str = "  keys: W/S forward/back  A/D left/right  R/F up/down  \
                        J/L yaw  I/K pitch  U/O roll  (held = deadman)  \
                        +/- speed  G gripper  Enter ready (study)  H home the arm  N new interaction  Q quit";

/// One movement key's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
enum Key {
    #[default]
    Up,
    /// Held until a release report (the terminal reports releases).
    Down,
    /// Counts as held until this instant (the terminal does not report releases).
    Until(Instant),
}

pub struct Keyboard {
    /// Per device axis and direction (+, −).
    keys: [[Key; 2]; DEVICE_AXES],
    releases_reported: bool,
    request: Option<Request>,
    quit: bool,
}

impl Keyboard {
    pub fn open() -> anyhow::Result<Self> {
        crossterm::terminal::enable_raw_mode().map_err(|e| {
            anyhow::anyhow!("the keyboard source needs an interactive terminal: {e}")
        })?;
        let releases_reported = crossterm::terminal::supports_keyboard_enhancement()
            .unwrap_or(false)
            && crossterm::execute!(
                std::io::stdout(),
                PushKeyboardEnhancementFlags(
                    KeyboardEnhancementFlags::DISAMBIGUATE_ESCAPE_CODES
                        | KeyboardEnhancementFlags::REPORT_EVENT_TYPES
                )
            )
            .is_ok();
        tracing::info!(
            "keyboard: {}",
            if releases_reported {
                "the terminal reports key releases: keys are held until released, and combine"
            } else {
                "the terminal does not report key releases: a key counts as held 700 ms after \
                 its press and 150 ms after each repeat; one key at a time"
            }
        );
        Ok(Keyboard {
            keys: [[Key::Up; 2]; DEVICE_AXES],
            releases_reported,
            request: None,
            quit: false,
        })
    }

    /// Applies one key event at `now`.
    fn on_key(&mut self, code: KeyCode, kind: KeyEventKind, modifiers: KeyModifiers, now: Instant) {
        let slot = match code {
            KeyCode::Char('w') => Some((1, 0)),
            KeyCode::Char('s') => Some((1, 1)),
            KeyCode::Char('d') => Some((0, 0)),
            KeyCode::Char('a') => Some((0, 1)),
            KeyCode::Char('r') => Some((2, 0)),
            KeyCode::Char('f') => Some((2, 1)),
            KeyCode::Char('l') => Some((3, 0)),
            KeyCode::Char('j') => Some((3, 1)),
            KeyCode::Char('i') => Some((4, 0)),
            KeyCode::Char('k') => Some((4, 1)),
            KeyCode::Char('o') => Some((5, 0)),
            KeyCode::Char('u') => Some((5, 1)),
            _ => None,
        };
        if let Some((axis, sign)) = slot {
            let key = &mut self.keys[axis][sign];
            *key = match (kind, self.releases_reported) {
                (KeyEventKind::Release, _) => Key::Up,
                (_, true) => Key::Down,
                (KeyEventKind::Press, false) => Key::Until(now + FIRST_HOLD),
                (KeyEventKind::Repeat, false) => Key::Until(now + REPEAT_HOLD),
            };
            return;
        }
        if kind == KeyEventKind::Release {
            return;
        }
        match code {
            KeyCode::Char('h') => self.request = Some(Request::Home),
            KeyCode::Enter => self.request = Some(Request::Ready),
            KeyCode::Char('n') => self.request = Some(Request::NewInteraction),
            KeyCode::Char('+') | KeyCode::Char('=') => self.request = Some(Request::Faster),
            KeyCode::Char('-') => self.request = Some(Request::Slower),
            KeyCode::Char('g') => {
                self.request = Some(Request::Gripper(crate::gripper::GripperInput::Toggle));
            }
            KeyCode::Char('q') | KeyCode::Esc => self.quit = true,
            KeyCode::Char('c') if modifiers.contains(KeyModifiers::CONTROL) => self.quit = true,
            _ => {}
        }
    }

    /// The axes and the deadman at `now`.
    fn axes(&self, now: Instant) -> ([f64; DEVICE_AXES], bool) {
        let held = |k: Key| match k {
            Key::Up => false,
            Key::Down => true,
            Key::Until(t) => now < t,
        };
        let mut axes = [0.0; DEVICE_AXES];
        let mut any = false;
        for (value, [plus, minus]) in axes.iter_mut().zip(self.keys) {
            let (plus, minus) = (held(plus), held(minus));
            any |= plus || minus;
            *value = plus as u8 as f64 - minus as u8 as f64;
        }
        (axes, any)
    }
}

impl Drop for Keyboard {
    fn drop(&mut self) {
        if self.releases_reported {
            let _ = crossterm::execute!(std::io::stdout(), PopKeyboardEnhancementFlags);
        }
        let _ = crossterm::terminal::disable_raw_mode();
    }
}

impl InputSource for Keyboard {
    fn name(&self) -> &'static str {
        "keyboard"
    }

    fn interactive(&self) -> bool {
        true
    }

    fn help(&self) -> Option<&'static str> {
        Some(HELP)
    }

    fn take_request(&mut self) -> Option<Request> {
        self.request.take()
    }

    fn read(&mut self, _: &View) -> Reading {
        while event::poll(Duration::ZERO).unwrap_or(false) {
            if let Ok(Event::Key(key)) = event::read() {
                self.on_key(key.code, key.kind, key.modifiers, Instant::now());
            }
        }
        if self.quit {
            return Reading::Done;
        }
        let (axes, deadman) = self.axes(Instant::now());
        Reading::Axes { axes, deadman }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keyboard(releases_reported: bool) -> Keyboard {
        Keyboard {
            keys: [[Key::Up; 2]; DEVICE_AXES],
            releases_reported,
            request: None,
            quit: false,
        }
    }

    /// The gripper key is a toggle request and no motion; its release is nothing.
    #[test]
    fn the_gripper_key_toggles_without_motion() {
        let t0 = Instant::now();
        let mut k = keyboard(true);
        k.on_key(KeyCode::Char('g'), KeyEventKind::Press, NONE, t0);
        k.on_key(KeyCode::Char('g'), KeyEventKind::Release, NONE, t0);
        assert_eq!(
            k.take_request(),
            Some(Request::Gripper(crate::gripper::GripperInput::Toggle))
        );
        assert_eq!(k.take_request(), None);
        assert_eq!(k.axes(t0), ([0.0; DEVICE_AXES], false));
    }

    const NONE: KeyModifiers = KeyModifiers::NONE;

    #[test]
    fn without_release_reports_the_deadman_holds_through_the_repeat_delay() {
        let mut k = keyboard(false);
        let t0 = Instant::now();
        let ms = |m| t0 + Duration::from_millis(m);
        k.on_key(KeyCode::Char('w'), KeyEventKind::Press, NONE, t0);
        // A terminal's usual repeat delays: 250, 500, 660 ms. No stutter before them.
        for t in (0..=660).step_by(10) {
            assert_eq!(
                k.axes(ms(t)),
                ([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], true),
                "released at {t} ms"
            );
        }
        // Repeats every 33 ms keep it held; after the last, it lets go within 150 ms.
        for t in (660..=2000).step_by(33) {
            k.on_key(KeyCode::Char('w'), KeyEventKind::Repeat, NONE, ms(t));
            assert!(k.axes(ms(t + 30)).1);
        }
        assert!(k.axes(ms(1980 + 149)).1);
        assert!(!k.axes(ms(1980 + 151)).1);
    }

    #[test]
    fn with_release_reports_keys_hold_until_released_and_combine() {
        let mut k = keyboard(true);
        let t0 = Instant::now();
        k.on_key(KeyCode::Char('w'), KeyEventKind::Press, NONE, t0);
        k.on_key(KeyCode::Char('d'), KeyEventKind::Press, NONE, t0);
        let later = t0 + Duration::from_secs(10);
        assert_eq!(k.axes(later), ([1.0, 1.0, 0.0, 0.0, 0.0, 0.0], true));
        k.on_key(KeyCode::Char('w'), KeyEventKind::Release, NONE, later);
        assert_eq!(k.axes(later), ([1.0, 0.0, 0.0, 0.0, 0.0, 0.0], true));
        k.on_key(KeyCode::Char('d'), KeyEventKind::Release, NONE, later);
        assert_eq!(k.axes(later), ([0.0; DEVICE_AXES], false));
        // The rotation keys are device axes 3–5, and a rotation key alone is the deadman.
        for (key, axis, sign) in [
            ('l', 3, 1.0),
            ('j', 3, -1.0),
            ('i', 4, 1.0),
            ('k', 4, -1.0),
            ('o', 5, 1.0),
            ('u', 5, -1.0),
        ] {
            k.on_key(KeyCode::Char(key), KeyEventKind::Press, NONE, later);
            let (axes, deadman) = k.axes(later);
            let mut want = [0.0; DEVICE_AXES];
            want[axis] = sign;
            assert_eq!((axes, deadman), (want, true), "{key}");
            k.on_key(KeyCode::Char(key), KeyEventKind::Release, NONE, later);
        }
    }

    #[test]
    fn home_new_interaction_and_quit_keys() {
        let mut k = keyboard(false);
        let t0 = Instant::now();
        k.on_key(KeyCode::Char('h'), KeyEventKind::Press, NONE, t0);
        assert_eq!(k.take_request(), Some(Request::Home));
        assert_eq!(k.take_request(), None);
        k.on_key(KeyCode::Char('n'), KeyEventKind::Press, NONE, t0);
        assert_eq!(k.take_request(), Some(Request::NewInteraction));
        k.on_key(KeyCode::Char('+'), KeyEventKind::Press, NONE, t0);
        assert_eq!(k.take_request(), Some(Request::Faster));
        k.on_key(KeyCode::Char('-'), KeyEventKind::Press, NONE, t0);
        assert_eq!(k.take_request(), Some(Request::Slower));
        k.on_key(KeyCode::Enter, KeyEventKind::Press, NONE, t0);
        assert_eq!(k.take_request(), Some(Request::Ready));
        assert!(!k.quit);
        k.on_key(KeyCode::Char('q'), KeyEventKind::Press, NONE, t0);
        assert!(k.quit);
    }
}
