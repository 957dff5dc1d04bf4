//! The keyboard in the terminal (raw mode): W/S forward/back, A/D left/right, R/F
//! up/down, Q or Esc to quit. Terminals report key presses and auto-repeat, not
//! releases, so a key counts as held for 150 ms after each press or repeat, and the
//! deadman is "a movement key is held".

use super::{InputSource, Reading, View};
use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use std::time::{Duration, Instant};

const HOLD: Duration = Duration::from_millis(150);

pub struct Keyboard {
    /// Last press per device axis direction: (axis, sign) → time.
    held: [[Option<Instant>; 2]; 3],
    quit: bool,
}

impl Keyboard {
    pub fn open() -> anyhow::Result<Self> {
        crossterm::terminal::enable_raw_mode().map_err(|e| {
            anyhow::anyhow!("the keyboard source needs an interactive terminal: {e}")
        })?;
        Ok(Keyboard {
            held: [[None; 2]; 3],
            quit: false,
        })
    }
}

impl Drop for Keyboard {
    fn drop(&mut self) {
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

    fn read(&mut self, _: &View) -> Reading {
        while event::poll(Duration::ZERO).unwrap_or(false) {
            let Ok(Event::Key(key)) = event::read() else {
                continue;
            };
            if key.kind == KeyEventKind::Release {
                continue;
            }
            let slot = match key.code {
                KeyCode::Char('w') => Some((1, 0)),
                KeyCode::Char('s') => Some((1, 1)),
                KeyCode::Char('d') => Some((0, 0)),
                KeyCode::Char('a') => Some((0, 1)),
                KeyCode::Char('r') => Some((2, 0)),
                KeyCode::Char('f') => Some((2, 1)),
                KeyCode::Char('q') | KeyCode::Esc => {
                    self.quit = true;
                    None
                }
                KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => {
                    self.quit = true;
                    None
                }
                _ => None,
            };
            if let Some((axis, sign)) = slot {
                self.held[axis][sign] = Some(Instant::now());
            }
        }
        if self.quit {
            return Reading::Done;
        }
        let now = Instant::now();
        let mut axes = [0.0; 3];
        let mut any = false;
        for (axis, value) in axes.iter_mut().enumerate() {
            let on = |i: usize| self.held[axis][i].is_some_and(|t| now.duration_since(t) < HOLD);
            let (plus, minus) = (on(0), on(1));
            any |= plus || minus;
            *value = plus as u8 as f64 - minus as u8 as f64;
        }
        Reading::Axes { axes, deadman: any }
    }
}
