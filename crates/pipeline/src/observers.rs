//! The statistics stream's observers: [`JsonLines`] writes each frame as one JSON object a
//! line (`--stats-jsonl`, the terminal profiler's input) and [`ChannelObserver`] sends an owned
//! copy to another thread. The data they consume is in `stats.rs`.

use std::io::Write;

use crate::record::{FrameRecord, Line};
use crate::stages::{Observer, StageError};
use crate::stats::FrameStats;

/// Writes each frame's statistics as one JSON object per line, without allocating: the
/// fields of [`FrameRecord`] (the schema is in `record.rs`).
pub struct JsonLines<W: Write> {
    out: W,
}

impl<W: Write> JsonLines<W> {
    /// Writes to `out` (wrap a file in a `BufWriter`).
    pub fn new(out: W) -> Self {
        JsonLines { out }
    }
    /// The writer back, flushed.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

impl<W: Write> Observer for JsonLines<W> {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        serde_json::to_writer(&mut self.out, &Line::of(st))?;
        self.out.write_all(b"\n")?;
        Ok(())
    }
}

/// Sends a [`FrameRecord`] per frame over a channel (allocates one per frame: it is a copy),
/// as any message type that can be made from one (the profiler's events). A receiver that has
/// gone away is not an error: the pipeline keeps running.
pub struct ChannelObserver<T = FrameRecord> {
    tx: std::sync::mpsc::Sender<T>,
}

impl ChannelObserver<FrameRecord> {
    /// An observer and the receiving end of its stream.
    pub fn new() -> (Self, std::sync::mpsc::Receiver<FrameRecord>) {
        let (tx, rx) = std::sync::mpsc::channel();
        (ChannelObserver { tx }, rx)
    }
}

impl<T: From<FrameRecord>> ChannelObserver<T> {
    /// An observer sending to `tx`.
    pub fn to(tx: std::sync::mpsc::Sender<T>) -> Self {
        ChannelObserver { tx }
    }
}

impl<T: From<FrameRecord>> Observer for ChannelObserver<T> {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        let _ = self.tx.send(T::from(FrameRecord::of(st)));
        Ok(())
    }
}
