//! Cross-check against rtamt (PyPI `rtamt`, discrete-time STL with past operators, offline;
//! in a venv under the target folder): runs tests/rtamt_crosscheck.py over 400 seeded random
//! formulas with past, bounded and unbounded operators, 30 random traces each (over 12,000
//! traces), comparing the offline evaluator at every position, the automaton's verdict, and
//! for pure past formulas the monitor of `G p` at every position (the past kept across its
//! resets); plus R_G1's cut-in exception in seconds at 0.1 s and 0.2 s. The script's header
//! states how rtamt's semantics map onto ours. Skipped, with a message, where the venv or
//! rtamt cannot be installed.

mod python;

#[test]
fn evaluator_automata_and_monitors_agree_with_rtamt() {
    python::crosscheck(
        "rtamt",
        "rtamt",
        "rtamt_crosscheck.py",
        &["--formulas", "400", "--traces", "30"],
        "traces",
    );
}
