//! The terminal screen of the interactive commands (`view`, `trial`): the alternate screen in
//! raw mode with the cursor hidden, restored on drop, also when drawing fails or the command
//! returns early with an error.

use crossterm::{cursor, event, execute, terminal};

/// The alternate screen in raw mode, restored on drop.
pub(crate) struct Screen {
    mouse: bool,
}

impl Screen {
    /// Enters the alternate screen; `mouse` also captures mouse events (the trial's clicks).
    /// On an error, whatever was already switched on is switched off again.
    pub(crate) fn enter(mouse: bool) -> std::io::Result<Screen> {
        terminal::enable_raw_mode()?;
        let mut out = std::io::stdout();
        let entered = if mouse {
            execute!(
                out,
                terminal::EnterAlternateScreen,
                cursor::Hide,
                event::EnableMouseCapture
            )
        } else {
            execute!(out, terminal::EnterAlternateScreen, cursor::Hide)
        };
        if let Err(e) = entered {
            let _ = terminal::disable_raw_mode();
            return Err(e);
        }
        Ok(Screen { mouse })
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        let mut out = std::io::stdout();
        if self.mouse {
            let _ = execute!(out, event::DisableMouseCapture);
        }
        let _ = execute!(out, cursor::Show, terminal::LeaveAlternateScreen);
        let _ = terminal::disable_raw_mode();
    }
}
