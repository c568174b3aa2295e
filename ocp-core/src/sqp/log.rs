//! The SQP's reports: a clock and the observer its notes go to.

use crate::observe::{Event, Observer};
use std::time::Instant;

/// The solve's clock and where its reports go.
pub(super) struct Log<'o> {
    pub(super) observer: &'o dyn Observer,
    pub(super) start: Instant,
}

impl Log<'_> {
    pub(super) fn line(&self, s: &str) {
        self.observer.observe(&Event::SqpNote(s));
    }
}
