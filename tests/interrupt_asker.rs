//! An embedding's interrupt (the Python package's Ctrl-C) through `interrupt::with_asker`:
//! it stops a run and every thread of a sweep soon after it is reported, leaves nothing
//! set for the next call, and stops no other call running at the same time. Its own test
//! binary: the askers count their questions in statics.

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use diffdrive::interrupt;
use diffdrive::master::{Options, Simulation};
use diffdrive::sweep::{Spec, Study, run_local};

static ASKED: AtomicUsize = AtomicUsize::new(0);

/// Reports an interrupt at its fifth question.
fn fifth() -> bool {
    ASKED.fetch_add(1, Ordering::SeqCst) >= 4
}

fn never() -> bool {
    false
}

#[test]
fn an_asker_stops_runs_and_sweeps_and_leaves_nothing_set() {
    let ssp = common::ssp_file("pi_loop");
    let options = Options {
        stop_time: Some(3600.0),
        record: Some(vec!["robot.x".into()]),
        record_every: 1000,
        ..Options::default()
    };
    let mut sim = Simulation::load(&ssp, options).unwrap();
    ASKED.store(0, Ordering::SeqCst);
    let (result, asked) = interrupt::with_asker(fifth, || sim.run_in_memory());
    assert!(asked);
    let e = format!("{:#}", result.expect_err("the run was interrupted"));
    // The fifth poll: the start of the run, then every 1000 points from t = 0.
    assert!(e.contains("interrupted at t = 3 s"), "{e}");
    assert!(!interrupt::interrupted(), "the flag outlived the call");

    // A sweep of 2000 runs (tens of seconds): stopped on both threads within a second.
    let spec = Spec::parse(
        &format!(
            "system = '{}'\nstop = 10.0\nmetrics = ['final:robot.x']\n[[parameters]]\n\
             name = 'robot.M'\ngrid = {{ from = 0.3, to = 0.7, count = 2000 }}\n",
            ssp.display()
        ),
        false,
    )
    .unwrap();
    let study = Study::new(spec).unwrap();
    ASKED.store(0, Ordering::SeqCst);
    let start = Instant::now();
    let (table, asked) = interrupt::with_asker(fifth, || {
        run_local(&study, &study.all_runs(), 2, false, false)
    });
    assert!(asked && table.is_err());
    assert!(start.elapsed().as_secs_f64() < 1.0, "{:?}", start.elapsed());

    // An asker that reports nothing changes nothing.
    let (table, asked) =
        interrupt::with_asker(never, || run_local(&study, &[0, 1, 2], 2, false, false));
    assert!(!asked);
    assert_eq!(table.unwrap().rows.len(), 3);
}

static OTHER_ASKED: AtomicUsize = AtomicUsize::new(0);

fn tenth() -> bool {
    OTHER_ASKED.fetch_add(1, Ordering::SeqCst) >= 9
}

#[test]
fn an_askers_interrupt_stops_its_own_call_and_no_other() {
    let ssp = common::ssp_file("pi_loop");
    let options = |stop: f64| Options {
        stop_time: Some(stop),
        record: Some(vec!["robot.x".into()]),
        record_every: 1000,
        ..Options::default()
    };
    let mut alone = Simulation::load(&ssp, options(600.0)).unwrap();
    let expected = alone.run_in_memory().unwrap().rows;
    let spec = Spec::parse(
        &format!(
            "system = '{}'\nstop = 10.0\nmetrics = ['final:robot.x']\n[[parameters]]\n\
             name = 'robot.M'\ngrid = {{ from = 0.3, to = 0.7, count = 2000 }}\n",
            ssp.display()
        ),
        false,
    )
    .unwrap();
    let study = Study::new(spec).unwrap();
    // Another thread's run of the same length, as a call of its own that nothing
    // interrupts, while this thread's call (a sweep on two threads) is interrupted.
    let other = std::thread::spawn(move || {
        let (result, asked) = interrupt::with_asker(never, || {
            alone.reset(&[])?;
            alone.run_in_memory()
        });
        (result.map(|r| r.rows), asked, Instant::now())
    });
    OTHER_ASKED.store(0, Ordering::SeqCst);
    let (table, asked) = interrupt::with_asker(tenth, || {
        run_local(&study, &study.all_runs(), 2, false, false)
    });
    let interrupted_at = Instant::now();
    assert!(asked && table.is_err());
    let (rows, other_asked, done) = other.join().unwrap();
    assert!(!other_asked);
    assert_eq!(rows.expect("the other call runs whole"), expected);
    assert!(
        done > interrupted_at,
        "the other run ended before the interrupt"
    );
}
