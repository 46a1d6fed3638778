//! The search over the segment duration `t_step` (paper §IV-D): grow from a first guess until
//! the SQP finds a feasible trajectory, then, for the optimum, bisect between the largest
//! duration known infeasible and the shortest known feasible one.
//!
//! [`DurationSearch`] knows nothing of the SQP: a *probe* is any function that tries one
//! duration and says [`Probe::Feasible`] (with what it found), [`Probe::Infeasible`] or
//! [`Probe::Stop`] (a time limit). [`Planner`](crate::Planner) probes with its seeds and the SQP;
//! the unit tests probe with a threshold, so the bracketing is checked on its own.

/// What one probe of a duration found.
#[derive(Clone, Debug, PartialEq)]
pub enum Probe<T> {
    /// A feasible result; its own duration ([`DurationSearch::run`]'s `duration`) may be shorter
    /// than the one probed (the planner retimes to the limits), never longer.
    Feasible(T),
    /// Nothing feasible at this duration.
    Infeasible,
    /// Stop the search now (a time limit).
    Stop,
}

/// Which part of the search a probe belongs to.
#[derive(Debug)]
pub enum Phase<'a, T> {
    /// Growing towards the first feasible duration.
    Grow,
    /// Bisecting below `best`, the shortest feasible result so far.
    Bisect {
        /// The shortest feasible result so far (a seed for the next probe).
        best: &'a T,
    },
}

/// How a search ended.
#[derive(Clone, Debug, PartialEq)]
pub enum SearchEnd<T> {
    /// The shortest feasible result found (bracketed to the tolerance when optimal, unless
    /// stopped during the bisection).
    Found(T),
    /// Every duration up to the maximum was infeasible.
    Exhausted,
    /// Stopped before anything feasible was found.
    Stopped,
}

/// The parameters of the search, s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DurationSearch {
    /// A duration known infeasible or impossible (the time bound): the search starts no lower
    /// and bisects no lower.
    pub lower: f64,
    /// The longest duration tried.
    pub max: f64,
    /// Factor by which a failed duration grows (> 1).
    pub growth: f64,
    /// Bisect until the bracket is this narrow.
    pub tolerance: f64,
    /// Bisect for the optimum (BOMP-cold) or stop at the first feasible duration (first-feasible).
    pub optimal: bool,
}

impl DurationSearch {
    /// Runs the search from the guess `start`; `duration` reads a result's duration, `probe`
    /// tries one. Errors of `probe` end the search and are returned.
    ///
    /// The grow phase tries `start` (raised to `lower`, capped at `max`) and multiplies by
    /// `growth` after each failure, trying `max` last; the bisection keeps the lower end at the
    /// largest infeasible duration seen and the upper end at the best result's duration.
    pub fn run<T, E>(
        &self,
        start: f64,
        duration: impl Fn(&T) -> f64,
        mut probe: impl FnMut(f64, Phase<'_, T>) -> Result<Probe<T>, E>,
    ) -> Result<SearchEnd<T>, E> {
        let mut t = start.max(self.lower).min(self.max);
        let mut infeasible_below = self.lower;
        let mut best = loop {
            match probe(t, Phase::Grow)? {
                Probe::Feasible(found) => break found,
                Probe::Stop => return Ok(SearchEnd::Stopped),
                Probe::Infeasible => {
                    infeasible_below = infeasible_below.max(t);
                    if t >= self.max {
                        return Ok(SearchEnd::Exhausted);
                    }
                    t = (t * self.growth).min(self.max);
                }
            }
        };
        if self.optimal {
            let mut lo = infeasible_below.min(duration(&best));
            while duration(&best) - lo > self.tolerance {
                let mid = 0.5 * (lo + duration(&best));
                match probe(mid, Phase::Bisect { best: &best })? {
                    Probe::Feasible(found) => {
                        if duration(&found) < duration(&best) {
                            best = found;
                        } else {
                            // a feasible result no shorter than the best cannot narrow the
                            // bracket (a probe broke its promise); stop rather than loop
                            break;
                        }
                    }
                    Probe::Infeasible => lo = mid,
                    Probe::Stop => break,
                }
            }
        }
        Ok(SearchEnd::Found(best))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEARCH: DurationSearch = DurationSearch {
        lower: 0.02,
        max: 0.4,
        growth: 1.5,
        tolerance: 0.001,
        optimal: true,
    };

    /// A fake SQP: feasible at and above `threshold`, returning the probed duration.
    fn threshold(
        threshold: f64,
        tried: &mut Vec<f64>,
    ) -> impl FnMut(f64, Phase<'_, f64>) -> Result<Probe<f64>, ()> + '_ {
        move |t, _| {
            tried.push(t);
            Ok(if t >= threshold {
                Probe::Feasible(t)
            } else {
                Probe::Infeasible
            })
        }
    }

    #[test]
    fn the_optimum_is_bracketed_to_the_tolerance() {
        for (start, star) in [
            (0.05, 0.137),
            (0.3, 0.137),
            (0.02, 0.021),
            (0.1, 0.399),
            (0.5, 0.25),
        ] {
            let mut tried = Vec::new();
            let end = SEARCH
                .run(start, |t: &f64| *t, threshold(star, &mut tried))
                .unwrap();
            let SearchEnd::Found(t) = end else {
                panic!("start {start}, threshold {star}: {end:?}");
            };
            assert!(t >= star && t - star <= SEARCH.tolerance, "{t} vs {star}");
            assert!(tried
                .iter()
                .all(|&x| (SEARCH.lower..=SEARCH.max).contains(&x)));
            // the grow phase goes up by the growth factor until the first success
            let first_ok = tried.iter().position(|&x| x >= star).unwrap();
            for w in tried[..=first_ok].windows(2) {
                assert!((w[1] - (w[0] * 1.5).min(0.4)).abs() < 1e-15, "{tried:?}");
            }
        }
    }

    #[test]
    fn first_feasible_stops_at_the_first_success() {
        let search = DurationSearch {
            optimal: false,
            ..SEARCH
        };
        let mut tried = Vec::new();
        let end = search
            .run(0.05, |t: &f64| *t, threshold(0.1, &mut tried))
            .unwrap();
        assert_eq!(end, SearchEnd::Found(0.05 * 1.5 * 1.5));
        assert_eq!(tried.len(), 3);
    }

    #[test]
    fn nothing_feasible_up_to_the_maximum_is_exhausted() {
        let mut tried = Vec::new();
        let end = SEARCH
            .run(0.05, |t: &f64| *t, threshold(0.5, &mut tried))
            .unwrap();
        assert_eq!(end, SearchEnd::Exhausted);
        assert_eq!(*tried.last().unwrap(), 0.4);
        assert_eq!(tried.iter().filter(|&&t| t == 0.4).count(), 1);
    }

    #[test]
    fn a_start_below_the_bound_starts_at_the_bound() {
        let mut tried = Vec::new();
        SEARCH
            .run(0.001, |t: &f64| *t, threshold(0.03, &mut tried))
            .unwrap();
        assert_eq!(tried[0], SEARCH.lower);
    }

    #[test]
    fn a_stop_while_growing_is_stopped_and_while_bisecting_keeps_the_best() {
        let end: SearchEnd<f64> = SEARCH
            .run(0.05, |t: &f64| *t, |_, _| Ok::<_, ()>(Probe::Stop))
            .unwrap();
        assert_eq!(end, SearchEnd::Stopped);
        let mut calls = 0;
        let end = SEARCH
            .run(
                0.3,
                |t: &f64| *t,
                |t, phase| {
                    calls += 1;
                    Ok::<_, ()>(match phase {
                        Phase::Grow => Probe::Feasible(t),
                        Phase::Bisect { .. } => Probe::Stop,
                    })
                },
            )
            .unwrap();
        assert_eq!((end, calls), (SearchEnd::Found(0.3), 2));
    }

    #[test]
    fn a_retimed_result_lowers_the_bracket_and_errors_end_the_search() {
        // the probe retimes: what it finds is 10 % shorter than asked, down to the threshold
        let mut tried = Vec::new();
        let end = SEARCH
            .run(
                0.3,
                |t: &f64| *t,
                |t, _| {
                    tried.push(t);
                    Ok::<_, ()>(if t >= 0.1 {
                        Probe::Feasible((0.9 * t).max(0.1))
                    } else {
                        Probe::Infeasible
                    })
                },
            )
            .unwrap();
        let SearchEnd::Found(t) = end else {
            panic!("{end:?}")
        };
        assert!((0.1..=0.1 + SEARCH.tolerance).contains(&t), "{t}");
        let err = SEARCH.run(0.3, |t: &f64| *t, |_, _| Err::<Probe<f64>, _>("broken"));
        assert_eq!(err, Err("broken"));
    }

    #[test]
    fn a_probe_that_does_not_shorten_the_best_ends_the_bisection() {
        let end = SEARCH
            .run(0.3, |t: &f64| *t, |_, _| Ok::<_, ()>(Probe::Feasible(0.3)))
            .unwrap();
        assert_eq!(end, SearchEnd::Found(0.3));
    }
}
