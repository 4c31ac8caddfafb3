//! `--level auto` and `--distance auto` around a run: the frame source that asks the
//! controller for each frame's level and source, and the observer that tells it what each
//! frame cost.

use super::{
    AutoChoice, BoundKind, DistanceChoice, FrameStats, Method, Observer, RenderParams, Session,
    Source, StageError, View,
};

impl Session<'_> {
    /// The `--level auto` controller for this session's first view: a ladder over its kind
    /// of volume from the coarsest to the finest, starting at the view's level. Pyramid levels
    /// of more than four triangles a pixel (or 2^20) are left out (their upload alone would
    /// stall a frame). Below the chunks' coarsest step come the pyramid levels coarser than
    /// any chunk level (a chunk draws at least its two triangles and walls; on a CPU device
    /// fewer can be faster). `None` where the method has no distance stage to tune.
    pub(super) fn auto_ladder(&self, tiles: bool) -> Option<crate::AutoLevel> {
        let mut v = self.view;
        if !v.method.needs_distance() || v.method == Method::Oracle {
            return None;
        }
        if tiles && v.bound != BoundKind::Pyramid {
            // The `tiles` source's ladder is over pyramid levels, from the one the size rule
            // picks.
            let f = self.pack.field();
            v.bound = BoundKind::Pyramid;
            v.level = RenderParams::exact()
                .level_for(f.width().max(f.depth()), self.pack.pyramid().len());
        }
        let pixels = u64::from(v.camera.width) * u64::from(v.camera.height);
        let cap = (4 * pixels).max(1 << 20);
        let pyramid = self.pack.pyramid();
        let small = |l: usize| {
            pyramid.level(l).is_some_and(|g| {
                2 * u64::from(g.width().max(2) - 1) * u64::from(g.depth().max(2) - 1) <= cap
            })
        };
        let n = match v.bound {
            BoundKind::Pyramid => pyramid.len(),
            _ => self.volumes(),
        };
        let volumes: Vec<(BoundKind, usize)> = match v.bound {
            BoundKind::Pyramid => (1..=n)
                .rev()
                .filter(|&l| small(l))
                .map(|l| (BoundKind::Pyramid, l))
                .collect(),
            BoundKind::Tin => (1..=n).rev().map(|l| (BoundKind::Tin, l)).collect(),
            BoundKind::Chunks => {
                let coarsest =
                    hc_cast::ChunkGrid::layout(pyramid, None).map_or(pyramid.len(), |g| g.levels.1);
                (coarsest + 1..=pyramid.len())
                    .rev()
                    .map(|l| (BoundKind::Pyramid, l))
                    .chain((1..=n).rev().map(|k| (BoundKind::Chunks, k)))
                    .collect()
            }
        };
        Some(crate::AutoLevel::ladder(
            v.method,
            &volumes,
            (v.bound, v.level),
        ))
    }

    /// The controller of frames marked `auto`: one ladder per source the session may choose
    /// (`--distance auto`: the GPU module on a real device first, then the `tiles` source;
    /// the `tiles` source alone beside a CPU device or none), else one for the session's own
    /// source.
    pub(super) fn auto_choice(&self) -> Option<AutoChoice> {
        let d = &self.distance;
        let arms = match self.cfg.distance {
            DistanceChoice::Auto if !self.pack.pyramid().is_empty() => {
                let mut arms = vec![(Some(Source::Tiles), self.auto_ladder(true)?)];
                if d.vulkan.is_some() && !d.device_cpu {
                    arms.insert(0, (Some(Source::Vulkan), self.auto_ladder(false)?));
                }
                arms
            }
            _ => vec![(
                None,
                self.auto_ladder(self.cfg.distance == DistanceChoice::Tiles)?,
            )],
        };
        Some(AutoChoice::new((self.view.method, self.view.bound), arms))
    }
}

/// A frame source whose `auto` views get their volume from the controller.
pub(super) struct AutoSource<'a, 'b> {
    pub(super) inner: &'a mut dyn hc_pipeline::FrameSource,
    pub(super) auto: &'b std::cell::RefCell<AutoChoice>,
}

impl hc_pipeline::FrameSource for AutoSource<'_, '_> {
    fn next_view(&mut self, frame: u64) -> Result<Option<View>, StageError> {
        let mut view = self.inner.next_view(frame)?;
        if let Some(v) = view.as_mut().filter(|v| v.auto) {
            self.auto.borrow_mut().apply(v);
        }
        Ok(view)
    }
}

/// Feeds the controller every `auto` frame's stage times.
pub(super) struct AutoObserver<'b> {
    pub(super) auto: &'b std::cell::RefCell<AutoChoice>,
}

impl Observer for AutoObserver<'_> {
    fn frame(&mut self, st: &FrameStats<'_>) -> Result<(), StageError> {
        if st.view.auto {
            let t = st.timings;
            self.auto.borrow_mut().record(
                st.view,
                st.distance_source,
                t.distance.ms(),
                t.cast.ms(),
                st.pipelined,
            );
        }
        Ok(())
    }
}
