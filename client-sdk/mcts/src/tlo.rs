//! The thresholded lexicographic order (TLO) on reward vectors (DESIGN.md §5).
//!
//! `l < r` iff at the first element `i` where not (both `l_i > τ_i` and `r_i > τ_i`) and
//! `l_i != r_i`, `l_i < r_i`; equal otherwise. Elements where both values exceed the threshold
//! are "good enough" and do not decide. The planner gives its last element the threshold
//! +infinity (so it always decides when reached); the comparison itself uses the thresholds as
//! given, as the acceptance cases require.

use std::cmp::Ordering;

/// Compares two vectors under the TLO with thresholds `tau` (at least as long as `l`).
pub fn tlo_cmp(l: &[f64], r: &[f64], tau: &[f64]) -> Ordering {
    let n = l.len();
    debug_assert!(r.len() == n && tau.len() >= n);
    for i in 0..n {
        let t = tau[i];
        if l[i] > t && r[i] > t {
            continue;
        }
        if l[i] != r[i] {
            return if l[i] < r[i] {
                Ordering::Less
            } else {
                Ordering::Greater
            };
        }
    }
    Ordering::Equal
}

/// `l < r` under the TLO.
pub fn tlo_less(l: &[f64], r: &[f64], tau: &[f64]) -> bool {
    tlo_cmp(l, r, tau) == Ordering::Less
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn acceptance_cases() {
        let (l, r) = ([10.0, 5.0, 10.0], [5.0, 10.0, 15.0]);
        assert!(!tlo_less(&l, &r, &[0.0, 0.0, 0.0]));
        assert!(tlo_less(&l, &r, &[0.0, 0.0, 20.0]));
        assert!(!tlo_less(&r, &l, &[0.0, 0.0, 20.0]));
        // a low first threshold lets the later elements decide; a high one does not
        assert!(!tlo_less(&l, &r, &[20.0, 0.0, f64::INFINITY]));
        assert!(tlo_less(&r, &l, &[20.0, 0.0, f64::INFINITY]));
    }

    proptest! {
        #[test]
        fn infinite_thresholds_give_the_plain_lexicographic_order(
            l in prop::collection::vec(-5i32..5, 3), r in prop::collection::vec(-5i32..5, 3)
        ) {
            let l: Vec<f64> = l.into_iter().map(f64::from).collect();
            let r: Vec<f64> = r.into_iter().map(f64::from).collect();
            let inf = [f64::INFINITY; 3];
            let lex = l.partial_cmp(&r).unwrap();
            prop_assert_eq!(tlo_cmp(&l, &r, &inf), lex);
        }

        #[test]
        fn the_order_is_antisymmetric(
            l in prop::collection::vec(-5i32..5, 4), r in prop::collection::vec(-5i32..5, 4),
            t in prop::collection::vec(-5i32..5, 4)
        ) {
            let f = |v: Vec<i32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
            let (l, r, t) = (f(l), f(r), f(t));
            prop_assert_eq!(tlo_cmp(&l, &r, &t), tlo_cmp(&r, &l, &t).reverse());
        }
    }
}
