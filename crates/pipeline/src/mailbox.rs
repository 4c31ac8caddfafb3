//! A bounded hand-off queue between two threads that never allocates after it is made: the
//! ring's workspaces move through it. (`std::sync::mpsc` registers blocked threads in a
//! growable list, which allocates the first time each channel blocks — in the middle of a
//! run — so the pipeline uses this instead.)

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};

struct Inner<T> {
    queue: VecDeque<T>,
    capacity: usize,
    sender_alive: bool,
    receiver_alive: bool,
}

struct Shared<T> {
    inner: Mutex<Inner<T>>,
    changed: Condvar,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, Inner<T>> {
        // Nothing panics while holding this lock (push, pop and flag writes only).
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The sending end.
pub(crate) struct Sender<T>(Arc<Shared<T>>);
/// The receiving end.
pub(crate) struct Receiver<T>(Arc<Shared<T>>);

/// A queue of at most `capacity` items (allocated now, never grown).
pub(crate) fn mailbox<T>(capacity: usize) -> (Sender<T>, Receiver<T>) {
    let shared = Arc::new(Shared {
        inner: Mutex::new(Inner {
            queue: VecDeque::with_capacity(capacity),
            capacity,
            sender_alive: true,
            receiver_alive: true,
        }),
        changed: Condvar::new(),
    });
    (Sender(Arc::clone(&shared)), Receiver(shared))
}

impl<T> Sender<T> {
    /// Queues `v`, waiting while the queue is full; gives it back when the receiver is gone.
    pub(crate) fn send(&self, v: T) -> Result<(), T> {
        let mut g = self.0.lock();
        loop {
            if !g.receiver_alive {
                return Err(v);
            }
            if g.queue.len() < g.capacity {
                g.queue.push_back(v);
                drop(g);
                self.0.changed.notify_all();
                return Ok(());
            }
            g = self
                .0
                .changed
                .wait(g)
                .unwrap_or_else(PoisonError::into_inner);
        }
    }
}

/// Why [`Receiver::try_recv`] returned nothing.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Empty {
    /// Nothing queued yet.
    Now,
    /// Nothing queued and the sender is gone.
    Forever,
}

impl<T> Receiver<T> {
    /// The next item, waiting for one; `None` once the queue is empty and the sender gone.
    pub(crate) fn recv(&self) -> Option<T> {
        let mut g = self.0.lock();
        loop {
            if let Some(v) = g.queue.pop_front() {
                drop(g);
                self.0.changed.notify_all();
                return Some(v);
            }
            if !g.sender_alive {
                return None;
            }
            g = self
                .0
                .changed
                .wait(g)
                .unwrap_or_else(PoisonError::into_inner);
        }
    }

    /// The next item if one is queued.
    pub(crate) fn try_recv(&self) -> Result<T, Empty> {
        let mut g = self.0.lock();
        match g.queue.pop_front() {
            Some(v) => {
                drop(g);
                self.0.changed.notify_all();
                Ok(v)
            }
            None if g.sender_alive => Err(Empty::Now),
            None => Err(Empty::Forever),
        }
    }
}

impl<T> Drop for Sender<T> {
    fn drop(&mut self) {
        self.0.lock().sender_alive = false;
        self.0.changed.notify_all();
    }
}

impl<T> Drop for Receiver<T> {
    fn drop(&mut self) {
        let mut g = self.0.lock();
        g.receiver_alive = false;
        // Items still queued are dropped here, by the receiver's thread.
        let queued = std::mem::take(&mut g.queue);
        drop(g);
        self.0.changed.notify_all();
        drop(queued);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::{Empty, mailbox};

    #[test]
    fn hands_over_in_order_and_reports_disconnection() {
        let (tx, rx) = mailbox::<u32>(2);
        let t = std::thread::spawn(move || {
            for i in 0..100 {
                tx.send(i).unwrap();
            }
        });
        let got: Vec<u32> = std::iter::from_fn(|| rx.recv()).collect();
        t.join().unwrap();
        assert_eq!(got, (0..100).collect::<Vec<_>>());
        assert_eq!(rx.try_recv(), Err(Empty::Forever));
        let (tx, rx) = mailbox::<u32>(1);
        assert_eq!(rx.try_recv(), Err(Empty::Now));
        drop(rx);
        assert_eq!(tx.send(5), Err(5));
    }
}
