//! Optimal one-to-one assignment (Kuhn 1955, Munkres 1957) in O(n³), with the potentials of
//! Jonker & Volgenant: the global answer, not greedy first-come.

/// A cost at or above this marks a pair that may not be assigned.
pub const FORBIDDEN: f64 = 1e12;

/// The assignment of rows to columns that minimises the total cost, over pairs cheaper than
/// [`FORBIDDEN`]; `result[row]` is the column, or `None`. Rows and columns may differ in number.
#[must_use]
pub fn assign(cost: &[Vec<f64>]) -> Vec<Option<usize>> {
    let n = cost.len();
    let m = cost.first().map_or(0, Vec::len);
    if n == 0 || m == 0 {
        return vec![None; n];
    }
    if n > m {
        // Solve the transpose: every column gets a row.
        let t: Vec<Vec<f64>> = (0..m).map(|j| (0..n).map(|i| cost[i][j]).collect()).collect();
        let cols = assign(&t);
        let mut out = vec![None; n];
        for (j, i) in cols.into_iter().enumerate() {
            if let Some(i) = i {
                out[i] = Some(j);
            }
        }
        return out;
    }
    // n ≤ m. 1-based potentials u (rows), v (columns); p[j] = row matched to column j.
    let big = FORBIDDEN;
    let c = |i: usize, j: usize| cost[i - 1][j - 1].min(big);
    let (mut u, mut v) = (vec![0.0f64; n + 1], vec![0.0f64; m + 1]);
    let (mut p, mut way) = (vec![0usize; m + 1], vec![0usize; m + 1]);
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let (mut delta, mut j1) = (f64::INFINITY, 0);
            for j in 1..=m {
                if !used[j] {
                    let cur = c(i0, j) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut out = vec![None; n];
    for j in 1..=m {
        if p[j] != 0 && cost[p[j] - 1][j - 1] < FORBIDDEN {
            out[p[j] - 1] = Some(j - 1);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(cost: &[Vec<f64>], a: &[Option<usize>]) -> f64 {
        a.iter().enumerate().filter_map(|(i, j)| j.map(|j| cost[i][j])).sum()
    }

    #[test]
    fn the_global_optimum_beats_greedy() {
        // Greedy takes (0, 0) = 1 and is left with (1, 1) = 10; the optimum pairs crosswise.
        let cost = vec![vec![1.0, 2.0], vec![2.0, 10.0]];
        assert_eq!(assign(&cost), vec![Some(1), Some(0)]);
    }

    #[test]
    fn rectangular_and_forbidden_pairs() {
        let cost = vec![vec![5.0, FORBIDDEN, 1.0], vec![FORBIDDEN, FORBIDDEN, FORBIDDEN]];
        assert_eq!(assign(&cost), vec![Some(2), None]);
        let tall = vec![vec![3.0], vec![1.0], vec![2.0]];
        assert_eq!(assign(&tall), vec![None, Some(0), None]);
        assert!(assign(&[]).is_empty());
    }

    #[test]
    fn matches_brute_force_on_small_random_matrices() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            ((s >> 33) % 100) as f64
        };
        for _ in 0..200 {
            let cost: Vec<Vec<f64>> = (0..4).map(|_| (0..4).map(|_| rnd()).collect()).collect();
            let a = assign(&cost);
            let mut best = f64::INFINITY;
            let perms = [
                [0, 1, 2, 3],
                [0, 1, 3, 2],
                [0, 2, 1, 3],
                [0, 2, 3, 1],
                [0, 3, 1, 2],
                [0, 3, 2, 1],
                [1, 0, 2, 3],
                [1, 0, 3, 2],
                [1, 2, 0, 3],
                [1, 2, 3, 0],
                [1, 3, 0, 2],
                [1, 3, 2, 0],
                [2, 0, 1, 3],
                [2, 0, 3, 1],
                [2, 1, 0, 3],
                [2, 1, 3, 0],
                [2, 3, 0, 1],
                [2, 3, 1, 0],
                [3, 0, 1, 2],
                [3, 0, 2, 1],
                [3, 1, 0, 2],
                [3, 1, 2, 0],
                [3, 2, 0, 1],
                [3, 2, 1, 0],
            ];
            for p in perms {
                best = best.min((0..4).map(|i| cost[i][p[i]]).sum());
            }
            assert!((total(&cost, &a) - best).abs() < 1e-9);
        }
    }
}
