//! Outputs besides the socket: the virtual scroll wheel.
//!
//! [`wheel`] turns scroll deltas into wheel reports (pure code); [`uinput`] owns the virtual
//! input device and its thread (the only user of evdev).

pub mod uinput;
pub mod wheel;
