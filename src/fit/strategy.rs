//! How a fit spends its refinements after the search: the rules of the probes, the
//! continuations and the polish. The evidence for each default value is in docs/TUNING.md.

/// The rules of a fit's stages after the search (`FitOptions::strategy`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Strategy {
    /// Levenberg-Marquardt iterations every start gets before the starts are ranked.
    pub probe_iters: u64,
    /// Probes whose deltas agree to this fraction stand at one level: one of them continues.
    pub probe_same_delta: f64,
    /// How many of the unconverged probes (one per level, best first) continue to convergence.
    pub continue_starts: usize,
    /// Of those, how many are chosen for their distance in parameter space, not their delta.
    pub diverse_starts: usize,
    /// Only probes within this factor of the best probe's delta may be chosen for distance.
    pub diverse_delta_factor: f64,
    /// The continuations take the geodesic acceleration (`refine::lm`), except on small scenes.
    pub continue_geodesic: bool,
    /// The cost-change tolerance (`LmConfig::ftol`, at least the solver's own) of continuations
    /// on a large scene's coarse subset: their ends are ranked and polished on every point, so
    /// the subset's own optimum is not worth the last digits.
    pub coarse_continue_ftol: f64,
    /// eps of the smoothed absolute deviation that probes and continuations minimize, as a
    /// fraction of the best start's delta (small scenes: least squares).
    pub refine_eps: f64,
    /// Scenes of fewer points are small: least-squares refinement without the geodesic
    /// acceleration, and polishes from the specular-only face too.
    pub small_scene_points: usize,
    /// Scenes of more points are large: their continuations run on the coarse subset too (the
    /// polish and every reported delta still use all the points).
    pub large_scene_points: usize,
    /// On small scenes, how many polish starts also polish from the specular-only face.
    pub small_scene_face_starts: usize,
    /// How many of the best refinement ends are polished towards the least delta.
    pub polish_starts: usize,
    /// Refinement ends whose deltas agree to this fraction are one optimum: one polish.
    pub polish_same_delta: f64,
    /// The polish's stages: eps of the smoothed absolute deviation, as fractions of the
    /// start's delta, each a short Levenberg-Marquardt run. A polish from a refinement's end
    /// that minimized that deviation at `refine_eps` already runs the last stage only; on
    /// small scenes (least-squares ends, and the specular-only face) it runs them all.
    pub polish_eps: [f64; 3],
    /// Iterations of each polish stage at most.
    pub polish_iters: u64,
    /// On scenes of more points, a polish from a refinement's end runs its stage first on an
    /// even thinning of the points to at most this many, then on all of them.
    pub polish_subset_points: usize,
    /// Refinements whose best delta lies within this factor of the best count as one basin.
    pub basin_tolerance: f64,
    /// Joint fits (several channels) search this many times `FitOptions::candidates`: one
    /// parameter set for channels that pull the index apart leaves more basins to find.
    pub joint_search_factor: u64,
    /// The search ranks on at most this many points of each channel of the probes' coarse
    /// subset, evenly thinned (`search::subset::search_subset`); joint fits on
    /// `joint_search_factor` times as many.
    pub search_points: usize,
}

impl Default for Strategy {
    fn default() -> Self {
        Self {
            probe_iters: 10,
            probe_same_delta: 1e-3,
            continue_starts: 6,
            diverse_starts: 2,
            diverse_delta_factor: 3.0,
            continue_geodesic: true,
            coarse_continue_ftol: 1e-5,
            refine_eps: 0.1,
            small_scene_points: 64,
            large_scene_points: 1_024,
            small_scene_face_starts: 2,
            polish_starts: 2,
            polish_same_delta: 1e-7,
            polish_eps: [0.1, 0.01, 0.001],
            polish_iters: 300,
            polish_subset_points: 65_536,
            basin_tolerance: 1.01,
            joint_search_factor: 2,
            search_points: 256,
        }
    }
}

impl Strategy {
    /// Whether a fit of `n_points` is a small scene.
    pub fn is_small(&self, n_points: usize) -> bool {
        n_points < self.small_scene_points
    }

    /// How many points of each channel the search of a fit over `n_channels` ranks on.
    pub fn search_points_per_channel(&self, n_channels: usize) -> usize {
        if n_channels > 1 {
            self.search_points
                .saturating_mul(self.joint_search_factor as usize)
        } else {
            self.search_points
        }
    }

    /// Whether a fit of `n_points` is a large scene.
    pub fn is_large(&self, n_points: usize) -> bool {
        n_points > self.large_scene_points
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_joint_fit_ranks_on_as_many_more_points_a_channel_as_it_searches_candidates() {
        let s = Strategy::default();
        assert_eq!(s.search_points_per_channel(1), s.search_points);
        let joint = s.search_points * s.joint_search_factor as usize;
        assert_eq!(s.search_points_per_channel(2), joint);
        assert_eq!(s.search_points_per_channel(5), joint);
    }
}
