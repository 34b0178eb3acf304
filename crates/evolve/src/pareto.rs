//! Pareto dominance, non-dominated sorting and crowding distance, with DEAP's semantics
//! (`deap.tools.emo`: `sortNondominated`, `assignCrowdingDist`, `selNSGA2`). Convention:
//! every objective is **minimised**.
//!
//! The orders DEAP produces are reproduced too, because they decide ties downstream: individuals
//! with identical objective vectors are grouped at the position of the first of them, the first
//! front lists the groups in order of first appearance, a later front in order of discovery (going
//! through the previous front in order, and through each member's dominated set in index order),
//! and crowding distances accumulate over stable sorts, one objective after another.

/// True if `a` Pareto-dominates `b`: no objective worse and at least one strictly better
/// (DEAP `Fitness.dominates`; NaN compares as neither better nor worse).
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    let mut strictly_better = false;
    for (&x, &y) in a.iter().zip(b) {
        if x > y {
            return false;
        }
        if x < y {
            strictly_better = true;
        }
    }
    strictly_better
}

/// Fast non-dominated sorting (Deb et al. 2002) as DEAP's `sortNondominated(individuals, k)`:
/// the fronts, each a list of indices into `objectives`, the first being the non-dominated set.
/// Sorting stops as soon as at least `min(k, n)` individuals are in fronts (the rest are left
/// out); `k = 0` gives no fronts. Use `k = usize::MAX` to sort everything.
pub fn non_dominated_sort<T: AsRef<[f64]>>(objectives: &[T], k: usize) -> Vec<Vec<usize>> {
    let n = objectives.len();
    if k == 0 || n == 0 {
        return Vec::new();
    }
    // Group identical objective vectors (DEAP keys a dict by the fitness; `==` on floats, so
    // 0.0 and -0.0 are the same key, as in Python).
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut keys: Vec<usize> = Vec::new();
    for i in 0..n {
        let fi = objectives[i].as_ref();
        match keys.iter().position(|&g| {
            let fg = objectives[g].as_ref();
            fg.len() == fi.len() && fg.iter().zip(fi).all(|(a, b)| a == b)
        }) {
            Some(g) => groups[g].push(i),
            None => {
                keys.push(i);
                groups.push(vec![i]);
            }
        }
    }
    let g = keys.len();
    // The pushes below happen in the same order as DEAP's appends, so every `dominated[p]` lists
    // the groups `p` dominates in increasing index order, as DEAP's does.
    let mut dominating = vec![0usize; g];
    let mut dominated: Vec<Vec<usize>> = vec![Vec::new(); g];
    let mut current = Vec::new();
    for i in 0..g {
        let fi = objectives[keys[i]].as_ref();
        for j in i + 1..g {
            let fj = objectives[keys[j]].as_ref();
            if dominates(fi, fj) {
                dominating[j] += 1;
                dominated[i].push(j);
            } else if dominates(fj, fi) {
                dominating[i] += 1;
                dominated[j].push(i);
            }
        }
        if dominating[i] == 0 {
            current.push(i);
        }
    }
    let mut fronts: Vec<Vec<usize>> = vec![current
        .iter()
        .flat_map(|&c| groups[c].iter().copied())
        .collect()];
    let mut sorted = fronts[0].len();
    let target = k.min(n);
    while sorted < target {
        let mut next = Vec::new();
        let mut front = Vec::new();
        for &p in &current {
            for &d in &dominated[p] {
                dominating[d] -= 1;
                if dominating[d] == 0 {
                    next.push(d);
                    sorted += groups[d].len();
                    front.extend(groups[d].iter().copied());
                }
            }
        }
        fronts.push(front);
        current = next;
    }
    fronts
}

/// DEAP's `assignCrowdingDist` for one front: the crowding distance of each member of `front`
/// (aligned with `front`). Per objective, the members are stably sorted by that objective (the
/// order carries over from one objective to the next, as DEAP sorts one list in place); the two
/// ends get `+inf`, every inner member adds `(next - prev) / (m (max - min))`; an objective with
/// `max == min` adds nothing beyond the two infinities.
pub fn crowding_distance<T: AsRef<[f64]>>(objectives: &[T], front: &[usize]) -> Vec<f64> {
    let len = front.len();
    let mut distances = vec![0.0; len];
    if len == 0 {
        return distances;
    }
    let m = objectives[front[0]].as_ref().len();
    let value = |slot: usize, i: usize| objectives[front[slot]].as_ref()[i];
    let mut crowd: Vec<usize> = (0..len).collect();
    for i in 0..m {
        // Python's sort is stable and compares with `<`; `total_cmp` agrees with it on the
        // values that reach here (finite or +inf).
        crowd.sort_by(|&a, &b| value(a, i).total_cmp(&value(b, i)));
        distances[crowd[0]] = f64::INFINITY;
        distances[crowd[len - 1]] = f64::INFINITY;
        let (lo, hi) = (value(crowd[0], i), value(crowd[len - 1], i));
        if hi == lo {
            continue;
        }
        let norm = m as f64 * (hi - lo);
        for w in crowd.windows(3) {
            distances[w[1]] += (value(w[2], i) - value(w[0], i)) / norm;
        }
    }
    distances
}

/// The outcome of [`select_nsga2`].
#[derive(Debug, Clone, PartialEq)]
pub struct Nsga2Selection {
    /// Indices of the chosen individuals, in DEAP's order: the complete fronts in order, then the
    /// members of the split front by decreasing crowding distance (stable).
    pub chosen: Vec<usize>,
    /// Front rank (0 = non-dominated) of each chosen individual, aligned with `chosen`.
    pub rank: Vec<usize>,
    /// Crowding distance of each chosen individual within its whole front, aligned with `chosen`.
    pub crowding: Vec<f64>,
}

/// DEAP's `selNSGA2(individuals, k)`: non-dominated sorting, crowding distance per front, the
/// complete fronts that fit, and the rest from the split front by decreasing crowding distance.
/// With `k = n` nothing is dropped: the population is only reordered by front (DEAP's NSGA-II
/// example does this once after generation 0 to assign the crowding distances).
pub fn select_nsga2<T: AsRef<[f64]>>(objectives: &[T], k: usize) -> Nsga2Selection {
    let fronts = non_dominated_sort(objectives, k);
    let mut selection = Nsga2Selection {
        chosen: Vec::new(),
        rank: Vec::new(),
        crowding: Vec::new(),
    };
    let last = fronts.len().saturating_sub(1);
    for (r, front) in fronts.iter().enumerate() {
        let d = crowding_distance(objectives, front);
        if r < last {
            selection.chosen.extend(front.iter().copied());
            selection.rank.extend(std::iter::repeat_n(r, front.len()));
            selection.crowding.extend(d);
        } else {
            let room = k.saturating_sub(selection.chosen.len());
            let mut order: Vec<usize> = (0..front.len()).collect();
            // `sorted(..., reverse=True)` keeps equal elements in their original order.
            order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
            for &o in order.iter().take(room) {
                selection.chosen.push(front[o]);
                selection.rank.push(r);
                selection.crowding.push(d[o]);
            }
        }
    }
    selection
}

/// Indices of the non-dominated members of `objectives` (the first front), in index order.
pub fn non_dominated<T: AsRef<[f64]>>(objectives: &[T]) -> Vec<usize> {
    (0..objectives.len())
        .filter(|&i| {
            let fi = objectives[i].as_ref();
            !objectives.iter().any(|o| dominates(o.as_ref(), fi))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dominance_is_strict_somewhere() {
        assert!(dominates(&[1.0, 2.0], &[1.0, 3.0]));
        assert!(!dominates(&[1.0, 2.0], &[1.0, 2.0]));
        assert!(!dominates(&[1.0, 4.0], &[2.0, 3.0]));
        assert!(dominates(&[1.0, 2.0], &[f64::INFINITY, 2.0]));
    }

    #[test]
    fn fronts_and_groups() {
        // 0 and 3 identical, 1 dominated by 0, 2 incomparable with 0, 4 dominated by 1
        let f = vec![
            vec![1.0, 1.0],
            vec![2.0, 2.0],
            vec![0.5, 3.0],
            vec![1.0, 1.0],
            vec![3.0, 3.0],
        ];
        let fronts = non_dominated_sort(&f, usize::MAX);
        assert_eq!(fronts, vec![vec![0, 3, 2], vec![1], vec![4]]);
        // stop once k are sorted
        assert_eq!(non_dominated_sort(&f, 3).len(), 1);
        assert_eq!(non_dominated(&f), vec![0, 2, 3]);
    }

    #[test]
    fn crowding_by_hand() {
        // a straight front of 4 points in 2 objectives: inner points get
        // ((x_next - x_prev)/(2*3)) + ((y_prev - y_next)/(2*3))
        let f = vec![
            vec![0.0, 3.0],
            vec![1.0, 2.0],
            vec![3.0, 0.0],
            vec![2.0, 1.0],
        ];
        let d = crowding_distance(&f, &[0, 1, 2, 3]);
        assert_eq!(d[0], f64::INFINITY);
        assert_eq!(d[2], f64::INFINITY);
        assert!((d[1] - (2.0 / 6.0 + 2.0 / 6.0)).abs() < 1e-15);
        assert!((d[3] - (2.0 / 6.0 + 2.0 / 6.0)).abs() < 1e-15);
    }
}
