//! Ctrl-C while the GIL is released: the run driver polls Python between chunks of steps.

use std::sync::{Arc, Mutex};

use pyo3::prelude::*;
use spherocyl_run::Interrupt;

/// An [`Interrupt`] that stops the driver once Python has a pending signal (Ctrl-C) and keeps
/// the exception its handler raised, to be raised again once the run has stopped cleanly.
pub struct PythonInterrupt {
    pending: Arc<Mutex<Option<PyErr>>>,
}

impl PythonInterrupt {
    /// A fresh poll, and the interrupt that uses it.
    pub fn new() -> (PythonInterrupt, Interrupt) {
        let pending: Arc<Mutex<Option<PyErr>>> = Arc::new(Mutex::new(None));
        let p = pending.clone();
        let interrupt = Interrupt {
            poll: Some(Arc::new(move || {
                Python::attach(|py| match py.check_signals() {
                    Ok(()) => false,
                    Err(e) => {
                        *p.lock().expect("the poll's own lock") = Some(e);
                        true
                    }
                })
            })),
            ..Default::default()
        };
        (PythonInterrupt { pending }, interrupt)
    }

    /// The exception of the signal that stopped the run, if one did.
    pub fn take(&self) -> Option<PyErr> {
        self.pending.lock().expect("the poll's own lock").take()
    }
}
