//! Undo and redo of parameter changes. A change is committed once the pointer is released, so
//! one slider drag is one step.

use crate::Preset;

/// The parameters' past and undone future.
#[derive(Clone, Debug, Default)]
pub struct History {
    committed: Option<Preset>,
    past: Vec<Preset>,
    future: Vec<Preset>,
}

/// How many steps are kept.
const DEPTH: usize = 200;

impl History {
    /// Records `now` as a step if it differs from the last committed parameters.
    pub fn commit(&mut self, now: &Preset) {
        match &self.committed {
            Some(c) if c == now => {}
            Some(c) => {
                self.past.push(c.clone());
                if self.past.len() > DEPTH {
                    self.past.remove(0);
                }
                self.future.clear();
                self.committed = Some(now.clone());
            }
            None => self.committed = Some(now.clone()),
        }
    }

    /// Starts again from `now` (after a preset is opened).
    pub fn reset(&mut self, now: &Preset) {
        *self = Self { committed: Some(now.clone()), ..Self::default() };
    }

    /// Steps back: returns the parameters to show, if there is an earlier step.
    pub fn undo(&mut self, now: &Preset) -> Option<Preset> {
        self.commit(now);
        let prev = self.past.pop()?;
        self.future.push(now.clone());
        self.committed = Some(prev.clone());
        Some(prev)
    }

    /// Steps forward again after an undo.
    pub fn redo(&mut self, now: &Preset) -> Option<Preset> {
        self.commit(now);
        let next = self.future.pop()?;
        self.past.push(now.clone());
        self.committed = Some(next.clone());
        Some(next)
    }

    /// True when there is something to undo.
    #[must_use]
    pub fn can_undo(&self, now: &Preset) -> bool {
        !self.past.is_empty() || self.committed.as_ref().is_some_and(|c| c != now)
    }

    /// True when there is something to redo.
    #[must_use]
    pub fn can_redo(&self) -> bool {
        !self.future.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_w(w: f32) -> Preset {
        let mut p = Preset::default();
        p.itti.w_i = w;
        p
    }

    #[test]
    fn undo_walks_back_through_committed_steps_and_redo_forward() {
        let mut h = History::default();
        h.reset(&with_w(0.1));
        h.commit(&with_w(0.2));
        h.commit(&with_w(0.3));
        assert_eq!(h.undo(&with_w(0.3)), Some(with_w(0.2)));
        assert_eq!(h.undo(&with_w(0.2)), Some(with_w(0.1)));
        assert_eq!(h.undo(&with_w(0.1)), None);
        assert_eq!(h.redo(&with_w(0.1)), Some(with_w(0.2)));
        // A new change after an undo drops the redo branch.
        h.commit(&with_w(0.9));
        assert!(!h.can_redo());
        assert_eq!(h.undo(&with_w(0.9)), Some(with_w(0.2)));
    }

    #[test]
    fn an_uncommitted_change_is_undone_first() {
        let mut h = History::default();
        h.reset(&with_w(0.1));
        assert!(h.can_undo(&with_w(0.5)));
        assert_eq!(h.undo(&with_w(0.5)), Some(with_w(0.1)));
    }
}
