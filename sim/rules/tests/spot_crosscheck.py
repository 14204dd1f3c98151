#!/usr/bin/env python3
"""Cross-check `ltlf` against Spot: for each formula f, our DFA must accept exactly the
non-empty finite words w for which Spot's deterministic Buchi automaton of `from_ltlf(f)`
accepts w (with alive) followed by !alive forever (explored exhaustively over the product of
the two automata). Spot has no empty word; our empty-word verdict is DESIGN.md's end check and
is not compared. (Spot's `to_finite` is not used: on some automata, e.g. that of `X 0`, it
loses edges and disagrees with Spot's own Buchi automaton.)

Bounded future operators are written in Spot's own syntax, which ours parses with Spot's
meaning: `F[a..b]`, `G[a..b]`, `X[n]` (weak: `X` nested) and `F[a..b!]`, `G[a..b!]`, `X[n!]`
(strong: `X[!]` nested). Our rtamt-style `F[a,b]` (strong) and `G[a,b]` (weak) are sent to
Spot as `F[a..b!]` and `G[a..b]`.

With `--traces M`, M random traces per formula also go through `ltlf eval` (the offline
evaluator: its verdict at the first position) and `ltlf monitor` (no violation and no final
penalty), each compared with Spot's automaton on the trace.

usage: spot_crosscheck.py LTLF_BINARY FORMULAS_FILE [--random N] [--traces M]
Exit 0 when all agree, 1 on a disagreement, 77 when Spot is not installed.
"""
import json
import os
import random
import re
import subprocess
import sys
import tempfile

try:
    import spot
    import buddy
except ImportError:
    print("Spot (python module `spot`, `pip install spottl`) not available: skipping")
    sys.exit(77)

ATOM = re.compile(r"\b([a-z_][a-z0-9_]*#[0-9]+)")


COMMA = re.compile(r"([FG])\[\s*(\d+)\s*,\s*(\d+)\s*\]")


def to_spot(f):
    # our F[a,b] is Spot's strong F[a..b!], our G[a,b] Spot's (weak) G[a..b]
    f = COMMA.sub(lambda m: "%s[%s..%s%s]" % (
        m.group(1), m.group(2), m.group(3), "!" if m.group(1) == "F" else ""), f)
    return ATOM.sub(lambda m: '"%s"' % m.group(1), f)


def ours(binary, f):
    out = subprocess.run([binary, "dfa", f], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def crosscheck(binary, f):
    d = ours(binary, f)
    n_atoms = len(d["atoms"])
    delta = {}
    for q, l, t in d["transitions"]:
        delta[(q, l)] = t
    accepting = set(d["accepting"])
    # Deterministic complete state-based Buchi automaton of Spot's LTLf -> LTL translation.
    aut = spot.translate(spot.from_ltlf(spot.formula(to_spot(f))), "deterministic", "complete", "sbacc")
    bdict = aut.get_dict()

    def letter_bdd(l, alive):
        b = buddy.bddtrue
        for ap in aut.ap():
            name = ap.ap_name()
            v = buddy.bdd_ithvar(bdict.varnum(ap))
            if name == "alive":
                on = alive
            else:
                on = (l >> d["atoms"].index(name)) & 1 == 1
            b = b & (v if on else buddy.bdd_not(v))
        return b

    letters = [letter_bdd(l, True) for l in range(1 << n_atoms)]
    end_letter = letter_bdd(0, False)

    def spot_step(s, b):
        for e in aut.out(s):
            if (e.cond & b) != buddy.bddfalse:
                return e.dst
        raise RuntimeError("Spot automaton not complete")

    def spot_accepts_end(s):
        # Read !alive forever: the run is a lasso; accepted iff its cycle has an accepting state.
        path = []
        while s not in path:
            path.append(s)
            s = spot_step(s, end_letter)
        cycle = path[path.index(s):]
        return any(aut.state_is_accepting(x) for x in cycle)

    def spot_accepts(word):
        st = aut.get_init_state_number()
        for l in word:
            st = spot_step(st, letters[l])
        return spot_accepts_end(st)

    start = (d["initial"], aut.get_init_state_number())
    seen = set()
    todo = []
    for l in range(1 << n_atoms):
        todo.append(((delta[(start[0], l)], spot_step(start[1], letters[l])), [l]))
    while todo:
        (q, s), word = todo.pop()
        if (q, s) in seen:
            continue
        seen.add((q, s))
        if (q in accepting) != spot_accepts_end(s):
            return "disagree on word %s (letters over %s): ours %s, Spot %s" % (
                word, d["atoms"], q in accepting, spot_accepts_end(s))
        for l in range(1 << n_atoms):
            todo.append(((delta[(q, l)], spot_step(s, letters[l])), word + [l]))
    return None, d["states"], aut.num_states(), d["atoms"], spot_accepts


def run_lines(binary, cmd, f, path):
    out = subprocess.run([binary, cmd, f, "--traces", path], capture_output=True, text=True,
                         check=True)
    return [json.loads(l) for l in out.stdout.splitlines()]


def crosscheck_traces(binary, f, atoms, spot_accepts, rng, count):
    """Random traces through `ltlf eval` and `ltlf monitor` against Spot's automaton."""
    n = len(atoms)
    traces = [[rng.randrange(1 << n) for _ in range(rng.randint(1, 12))] for _ in range(count)]
    fd, path = tempfile.mkstemp(suffix=".jsonl")
    with os.fdopen(fd, "w") as out:
        for t in traces:
            steps = [{a: bool((l >> i) & 1) for i, a in enumerate(atoms)} for l in t]
            out.write(json.dumps(steps) + "\n")
    try:
        evals = run_lines(binary, "eval", f, path)
        mons = run_lines(binary, "monitor", f, path)
    finally:
        os.unlink(path)
    for t, e, m in zip(traces, evals, mons):
        want = spot_accepts(t)
        if e["holds"] != want:
            return "evaluator disagrees on %s (letters over %s): ours %s, Spot %s" % (
                t, atoms, e["holds"], want)
        held = m["violations"] == 0 and m["final_penalty"] == 0
        if held != want:
            return "monitor disagrees on %s (letters over %s): ours %s, Spot %s" % (
                t, atoms, held, want)
    return None


def random_formula(rng, depth, bounded=False):
    if depth == 0 or rng.random() < 0.25:
        return rng.choice(["a", "b", "c", "a", "b", "c", "true", "false"])
    ops = ["!", "X", "X[!]", "F", "G", "&", "|", "->", "<->", "xor", "U", "R", "W", "M"]
    if bounded:
        ops += ["Fb", "Gb", "Xn", "Fb", "Gb", "Fc", "Gc"]
    op = rng.choice(ops)
    sub = lambda: random_formula(rng, depth - 1, bounded)
    if op in ("Fb", "Gb"):
        a = rng.randint(0, 3)
        b = rng.randint(a, 4)
        bang = rng.choice(["", "!"])
        return "%s[%d..%d%s](%s)" % (op[0], a, b, bang, sub())
    if op in ("Fc", "Gc"):
        a = rng.randint(0, 3)
        return "%s[%d,%d](%s)" % (op[0], a, rng.randint(a, 4), sub())
    if op == "Xn":
        return "X[%d%s](%s)" % (rng.randint(0, 4), rng.choice(["", "!"]), sub())
    if op in ("!", "X", "X[!]", "F", "G"):
        return "%s(%s)" % (op, sub())
    return "(%s) %s (%s)" % (sub(), op, sub())


def main():
    binary, path = sys.argv[1], sys.argv[2]
    formulas = [l.strip() for l in open(path) if l.strip() and not l.startswith("#")]
    if "--random" in sys.argv:
        n = int(sys.argv[sys.argv.index("--random") + 1])
        rng = random.Random(20261212)
        formulas += [random_formula(rng, 4) for _ in range(n)]
        # bounded operators too, in a stream of their own (the formulas above stay the same)
        formulas += [random_formula(rng, 4, bounded=True) for _ in range(n)]
    n_traces = 0
    if "--traces" in sys.argv:
        n_traces = int(sys.argv[sys.argv.index("--traces") + 1])
    trace_rng = random.Random(20260611)
    failures = 0
    traces = 0
    for f in formulas:
        r = crosscheck(binary, f)
        if isinstance(r, str):
            failures += 1
            print("MISMATCH %s: %s" % (f, r))
            continue
        if n_traces:
            bad = crosscheck_traces(binary, f, r[3], r[4], trace_rng, n_traces)
            traces += n_traces
            if bad:
                failures += 1
                print("MISMATCH %s: %s" % (f, bad))
                continue
        print("ok %-60s ours %d states, Spot %d states" % (f, r[1], r[2]))
    print("%d formulas, %d random traces, %d mismatches" % (len(formulas), traces, failures))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
