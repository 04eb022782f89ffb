//! Ctrl-C and SIGTERM: a flag that the long loops (the master's run, the training-data
//! generator) poll, so that an interrupted run returns an error ("interrupted") and its
//! destructors remove the unpacked FMUs and the temporary output file.
//!
//! A program that embeds the library (the Python package) learns of an interrupt its own
//! way: [`with_asker`] has every poll on the calling thread ask it too, and an interrupt
//! it reports stops the other threads of the call as a signal would.
//!
//! The handler only sets the flag while some code that polls it is alive (a [`Polling`]
//! guard: a loaded [`super::Simulation`], a running generator, an output file being
//! written); otherwise, and on a second signal, it ends the process at once with status
//! 130 (128 + SIGINT), as the default action would.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{Result, bail};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static POLLERS: AtomicUsize = AtomicUsize::new(0);

/// The exit status of an interrupted command.
pub const EXIT_STATUS: i32 = 130;

/// Installs the handler of SIGINT, SIGTERM and SIGHUP (once per process; the CLI calls it).
pub fn install() -> Result<()> {
    ctrlc::set_handler(|| {
        let again = INTERRUPTED.swap(true, Ordering::SeqCst);
        if again || POLLERS.load(Ordering::SeqCst) == 0 {
            std::process::exit(EXIT_STATUS);
        }
    })?;
    Ok(())
}

thread_local! {
    /// This thread's asker of [`with_asker`].
    static ASKER: Cell<Option<fn() -> bool>> = const { Cell::new(None) };
}

/// Whether a signal arrived (or this thread's asker reports an interrupt).
#[inline]
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::Relaxed) || asked()
}

#[cold]
fn asked() -> bool {
    let interrupt = ASKER.with(|a| a.get().is_some_and(|ask| ask()));
    if interrupt {
        INTERRUPTED.store(true, Ordering::SeqCst);
    }
    interrupt
}

/// Runs `f` with `ask` consulted at every poll on this thread (about every 1000
/// communication points and between the runs of a sweep), and returns what `f` returned
/// and whether `ask` reported an interrupt. That interrupt ends `f` only: the flag is
/// cleared again before this returns.
pub fn with_asker<R>(ask: fn() -> bool, f: impl FnOnce() -> R) -> (R, bool) {
    struct Restore(Option<fn() -> bool>);
    impl Drop for Restore {
        fn drop(&mut self) {
            ASKER.with(|a| a.set(self.0));
        }
    }
    let _restore = Restore(ASKER.with(|a| a.replace(Some(ask))));
    let before = INTERRUPTED.load(Ordering::SeqCst);
    let result = f();
    let asked = !before && INTERRUPTED.load(Ordering::SeqCst);
    if asked {
        INTERRUPTED.store(false, Ordering::SeqCst);
    }
    (result, asked)
}

/// `Err("interrupted")` once a signal arrived.
#[inline]
pub fn check() -> Result<()> {
    if interrupted() {
        bail!("interrupted");
    }
    Ok(())
}

/// While one is alive, a signal sets the flag instead of ending the process: hold one for
/// as long as something must be cleaned up and a loop polls [`check`].
#[derive(Debug)]
pub struct Polling(());

impl Polling {
    pub fn new() -> Polling {
        POLLERS.fetch_add(1, Ordering::SeqCst);
        Polling(())
    }
}

impl Default for Polling {
    fn default() -> Self {
        Polling::new()
    }
}

impl Drop for Polling {
    fn drop(&mut self) {
        POLLERS.fetch_sub(1, Ordering::SeqCst);
    }
}
