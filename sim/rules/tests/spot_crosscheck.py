#!/usr/bin/env python3
"""Cross-check `ltlf dfa` against Spot: for each formula f, our DFA must accept exactly the
non-empty finite words w for which Spot's deterministic Buchi automaton of `from_ltlf(f)`
accepts w (with alive) followed by !alive forever. Spot has no empty word; our empty-word
verdict is DESIGN.md's end check and is not compared. (Spot's `to_finite` is not used: on some
automata, e.g. that of `X 0`, it loses edges and disagrees with Spot's own Buchi automaton.)

usage: spot_crosscheck.py LTLF_BINARY FORMULAS_FILE [--random N]
Exit 0 when all agree, 1 on a disagreement, 77 when Spot is not installed.
"""
import json
import random
import re
import subprocess
import sys

try:
    import spot
    import buddy
except ImportError:
    print("Spot (python module `spot`, `pip install spottl`) not available: skipping")
    sys.exit(77)

ATOM = re.compile(r"\b([a-z_][a-z0-9_]*#[0-9]+)")


def to_spot(f):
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
    return None, d["states"], aut.num_states()


def random_formula(rng, depth):
    if depth == 0 or rng.random() < 0.25:
        return rng.choice(["a", "b", "c", "a", "b", "c", "true", "false"])
    op = rng.choice(["!", "X", "X[!]", "F", "G", "&", "|", "->", "<->", "xor", "U", "R", "W", "M"])
    if op in ("!", "X", "X[!]", "F", "G"):
        return "%s(%s)" % (op, random_formula(rng, depth - 1))
    return "(%s) %s (%s)" % (random_formula(rng, depth - 1), op, random_formula(rng, depth - 1))


def main():
    binary, path = sys.argv[1], sys.argv[2]
    formulas = [l.strip() for l in open(path) if l.strip() and not l.startswith("#")]
    if "--random" in sys.argv:
        n = int(sys.argv[sys.argv.index("--random") + 1])
        rng = random.Random(20261212)
        formulas += [random_formula(rng, 4) for _ in range(n)]
    failures = 0
    for f in formulas:
        r = crosscheck(binary, f)
        if isinstance(r, str):
            failures += 1
            print("MISMATCH %s: %s" % (f, r))
        else:
            print("ok %-60s ours %d states, Spot %d states" % (f, r[1], r[2]))
    print("%d formulas, %d mismatches" % (len(formulas), failures))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
