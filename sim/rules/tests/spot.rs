//! Cross-check against Spot (PyPI `spottl`, in a venv under the target folder): runs
//! tests/spot_crosscheck.py over the formula set in tests/spot/formulas.txt plus 200 seeded
//! random formulas with Spot's operators and 200 with its bounded ones (`F[a..b]`, `G[a..b!]`,
//! `X[n]`, ...), the automata compared exhaustively, and 25 random traces per formula through
//! the offline evaluator and the monitor (over 11,000 traces). Skipped, with a message, where
//! the venv or Spot cannot be installed.

mod python;

#[test]
fn dfa_agrees_with_spot() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let formulas = format!("{dir}/tests/spot/formulas.txt");
    python::crosscheck(
        "Spot",
        "spot, buddy",
        "spot_crosscheck.py",
        &[&formulas, "--random", "200", "--traces", "25"],
        "random traces",
    );
}
