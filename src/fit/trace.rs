//! A fit's error against run time: what the user would have had, had the fit stopped then.

use super::TracePoint;
use super::polish::Steps;

/// The trace of a fit as it is assembled: the search's entries, then the running minimum of
/// every later stage's steps.
pub(super) struct Trace {
    points: Steps,
}

impl Trace {
    /// The search's entries: its own per-chunk trace, or, where it ranked on a coarse subset,
    /// one entry at its end with the best start's delta over all the points.
    pub fn of_search(search_trace: &Steps, coarse: bool, search_s: f64, best: f64) -> Self {
        let points = if coarse {
            vec![(search_s, best)]
        } else {
            search_trace.clone()
        };
        Self { points }
    }

    /// Adds the running minimum of `steps` (every refinement's and polish's steps on the fit's
    /// clock). Entries are deltas to rounding (the search's in f32, the polish's from its
    /// transformed residuals): none counts below the answer's delta, formed exactly.
    pub fn add_running_min(
        &mut self,
        mut steps: Steps,
        search_s: f64,
        search_best: f64,
        answer: f64,
    ) {
        steps.sort_by(|a, b| a.0.total_cmp(&b.0));
        for e in self.points.iter_mut() {
            e.1 = e.1.max(answer);
        }
        let mut running = self
            .points
            .last()
            .map_or(f64::INFINITY, |p| p.1)
            .min(search_best.max(answer));
        if self.points.is_empty() {
            self.points.push((search_s, running));
        }
        for (t, d) in steps {
            let d = d.max(answer);
            if d < running {
                running = d;
                self.points.push((t, d));
            }
        }
    }

    /// The trace, ending at the reported delta at the fit's end.
    pub fn finish(mut self, time_s: f64, answer: f64) -> Vec<TracePoint> {
        self.points.push((time_s, answer));
        self.points
            .into_iter()
            .map(|(t_s, delta)| TracePoint { t_s, delta })
            .collect()
    }
}
