//! Ctrl-C, SIGTERM, SIGHUP and SIGQUIT: a flag that the long loops (the master's run, the
//! training-data generator) poll, so that an interrupted run returns an error
//! ("interrupted") and its destructors remove the unpacked FMUs and the temporary output
//! file.
//!
//! A program that embeds the library (the Python package) learns of an interrupt its own
//! way: [`with_asker`] has every poll on the calling thread ask it too. An interrupt it
//! reports stops that call only, on every thread the call runs on ([`Call::enter`]), and no
//! other call running at the same time; a signal stops every call.
//!
//! The handler only sets the flag while some code that polls it is alive (a [`Polling`]
//! guard: a loaded [`super::Simulation`], a running generator, an output file being
//! written); otherwise, and on a second signal, it runs the cleanup [`install`] was given
//! (the CLI's: `scratch::remove_all`, the unpacked archives, whose destructors will not run)
//! and ends the process at once with status 130 (128 + SIGINT).

use std::cell::{Cell, RefCell};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use anyhow::{Result, bail};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static POLLERS: AtomicUsize = AtomicUsize::new(0);
/// What runs before the handler ends the process at once.
static CLEANUP: OnceLock<fn()> = OnceLock::new();

/// The exit status of an interrupted command.
pub const EXIT_STATUS: i32 = 130;

/// What the handler does with a signal: on the first while something polls, set the flag;
/// otherwise clean up and exit.
fn on_signal() {
    let again = INTERRUPTED.swap(true, Ordering::SeqCst);
    if again || POLLERS.load(Ordering::SeqCst) == 0 {
        if let Some(cleanup) = CLEANUP.get() {
            cleanup();
        }
        std::process::exit(EXIT_STATUS);
    }
}

/// Installs the handler of SIGINT, SIGTERM, SIGHUP and SIGQUIT (once per process; the CLI
/// calls it), with `cleanup` to run before it ends the process at once. `signal-hook`'s
/// iterator, since `ctrlc` has no SIGQUIT: like `ctrlc` it hands each signal to an
/// ordinary thread, where removing files and exiting are allowed.
#[cfg(unix)]
pub fn install(cleanup: fn()) -> Result<()> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGQUIT, SIGTERM};
    let _ = CLEANUP.set(cleanup);
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP, SIGQUIT])?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for _ in signals.forever() {
                on_signal();
            }
        })?;
    Ok(())
}

/// Installs the handler of Ctrl-C and the console's close (once per process).
#[cfg(not(unix))]
pub fn install(cleanup: fn()) -> Result<()> {
    let _ = CLEANUP.set(cleanup);
    ctrlc::set_handler(on_signal)?;
    Ok(())
}

/// One call of [`with_asker`]: its own interrupt flag, shared by the threads it runs on.
#[derive(Clone, Debug, Default)]
pub struct Call(Option<Arc<AtomicBool>>);

thread_local! {
    /// This thread's asker of [`with_asker`].
    static ASKER: Cell<Option<fn() -> bool>> = const { Cell::new(None) };
    /// The call this thread works for (none outside [`with_asker`]).
    static CALL: RefCell<Call> = const { RefCell::new(Call(None)) };
}

impl Call {
    /// The call the calling thread works for: hand it to the threads it starts.
    pub fn current() -> Call {
        CALL.with(|c| c.borrow().clone())
    }

    /// Runs `f` on this thread as part of the call: an interrupt of the call stops its
    /// polls too.
    pub fn enter<R>(&self, f: impl FnOnce() -> R) -> R {
        struct Restore(Call);
        impl Drop for Restore {
            fn drop(&mut self) {
                CALL.with(|c| *c.borrow_mut() = std::mem::take(&mut self.0));
            }
        }
        let _restore = Restore(CALL.with(|c| c.replace(self.clone())));
        f()
    }

    fn interrupted(&self) -> bool {
        self.0.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

/// Whether a signal arrived, or the call of this thread was interrupted (its asker, asked
/// now on the thread that runs [`with_asker`], reports an interrupt).
#[inline]
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::Relaxed) || asked()
}

#[cold]
fn asked() -> bool {
    // Cloned out: the asker may run code (Python's signal handlers) that enters a call.
    let call = Call::current();
    if call.interrupted() {
        return true;
    }
    let interrupt = ASKER.with(|a| a.get()).is_some_and(|ask| ask());
    if interrupt && let Some(flag) = &call.0 {
        flag.store(true, Ordering::SeqCst);
    }
    interrupt
}

/// Runs `f` as a call of its own with `ask` consulted at every poll on this thread (about
/// every 1000 communication points and between the runs of a sweep), and returns what `f`
/// returned and whether `ask` reported an interrupt. That interrupt ends `f` and the
/// threads it handed its [`Call`] to, and nothing else.
pub fn with_asker<R>(ask: fn() -> bool, f: impl FnOnce() -> R) -> (R, bool) {
    struct Restore(Option<fn() -> bool>);
    impl Drop for Restore {
        fn drop(&mut self) {
            ASKER.with(|a| a.set(self.0));
        }
    }
    let _restore = Restore(ASKER.with(|a| a.replace(Some(ask))));
    let call = Call(Some(Arc::new(AtomicBool::new(false))));
    let result = call.enter(f);
    (result, call.interrupted())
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
