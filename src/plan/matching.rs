//! Bipartite matching (Kuhn's augmenting paths): can every vehicle get a distinct waypoint it
//! may serve? `every_vehicle_used` needs exactly that, so the greedy baseline keeps such a
//! matching possible while it assigns, and the large-scale search starts from one.

/// A maximum matching of left items to distinct right items. `options[l]` lists the right
/// items (below `right`) that l may take, preferred first; the result gives each left item its
/// match, `None` when it has none.
pub fn maximum(options: &[Vec<usize>], right: usize) -> Vec<Option<usize>> {
    let mut owner: Vec<Option<usize>> = vec![None; right];
    for l in 0..options.len() {
        let mut seen = vec![false; right];
        augment(options, l, &mut owner, &mut seen);
    }
    let mut matched = vec![None; options.len()];
    for (r, o) in owner.iter().enumerate() {
        if let Some(l) = o {
            matched[*l] = Some(r);
        }
    }
    matched
}

/// Tries to give left item l a right item, moving earlier matches along an alternating path.
fn augment(
    options: &[Vec<usize>],
    l: usize,
    owner: &mut [Option<usize>],
    seen: &mut [bool],
) -> bool {
    for &r in &options[l] {
        if seen[r] {
            continue;
        }
        seen[r] = true;
        let free = match owner[r] {
            None => true,
            Some(other) => augment(options, other, owner, seen),
        };
        if free {
            owner[r] = Some(l);
            return true;
        }
    }
    false
}

/// True when every left item can be matched.
pub fn is_perfect(options: &[Vec<usize>], right: usize) -> bool {
    maximum(options, right).iter().all(Option::is_some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternating_paths_find_the_perfect_matching() {
        // 0 prefers a, but 1 can only take a: 0 must move to b.
        let options = vec![vec![0, 1], vec![0]];
        assert_eq!(maximum(&options, 2), vec![Some(1), Some(0)]);
        assert!(is_perfect(&options, 2));
        // Two items competing for one right item.
        let options = vec![vec![0], vec![0], vec![1, 2]];
        let m = maximum(&options, 3);
        assert_eq!(m.iter().filter(|x| x.is_some()).count(), 2);
        assert!(!is_perfect(&options, 3));
    }
}
