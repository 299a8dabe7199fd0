"""Which mutmut verdicts still hold for the present source.

mutmut names a mutant by its function and a number, and stores in each ``X.py.meta`` the hash of
every function's source (``hash_by_function_name``). A verdict from an older ``mutants/`` tree is
about the present code exactly when the function's hash there equals today's: same source, same
mutants, same numbering. Given today's ``mutants/`` (made by ``mutmut run``, results or not) and any
number of older trees, this prints per module: mutants, and of them those with a verdict on the
present source (killed, timeout, survived, other: mutmut's "no tests" and the like), stale (the
function changed since every run that has results for it) and without any stored verdict (never
run, or run in a tree since regenerated); ``--list`` prints the stale and unstored mutants' globs
per function, ``--names FILE`` writes their names, ``--survivors`` lists the present survivors.

Usage: python scripts/mutants_audit.py mutants/src OLD/mutants/src ... [--hand J.json[=TREE] ...]
       [--list] [--names FILE] [--survivors]

Each mutant's verdict is the newest (by the file's time; today's tree too) among the trees whose
hash of its function matches. ``--hand`` takes verdicts of mutants run by hand (JSON: name ->
"killed"/"survived"/"timeout", or [verdict, seconds]). ``J.json=TREE`` says
the runs were made in TREE (``present`` for today's): the verdict holds where TREE's hash of the
function is today's. Without ``=TREE`` the file does not say where it was run, and its verdict is
taken only where every tree that has the function agrees with today's hash of it (the function
unchanged since the oldest tree given).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path

#: mutmut 3.10's exit codes (mutmut/stats.py, ``status_by_exit_code``); any other is counted "other"
KIND = {1: "killed", 3: "killed", 0: "survived", 36: "timeout", -24: "timeout", 24: "timeout", 152: "timeout",
        255: "timeout", 5: "no tests", 33: "no tests", 34: "skipped"}


def load(root: Path) -> dict[str, dict]:
    """Module path (relative to ``root``) -> its meta JSON, plus its time as ``_mtime``."""
    out = {}
    for meta in root.rglob("*.py.meta"):
        data = json.loads(meta.read_text())
        data["_mtime"] = meta.stat().st_mtime
        out[str(meta.relative_to(root))] = data
    return out


def function_of(key: str) -> str:
    """``pkg.mod.x_f__mutmut_3`` -> ``x_f``."""
    return key.rpartition(".")[2].rpartition("__mutmut_")[0]


def same_source(tree: dict[str, dict], module: str, fn: str, hashes: dict[str, str]) -> bool:
    """Whether ``tree`` holds ``module`` with the present hash of function ``fn``."""
    return tree.get(module, {}).get("hash_by_function_name", {}).get(fn) == hashes.get(fn)


def verdicts(key: str, module: str, meta: dict, code, olds, hand) -> tuple[list[tuple], bool]:
    """The stored verdicts of mutant ``key`` about the present source, as (time, source, exit code), and
    whether it has run on another source (stale if no verdict is left)."""
    fn, hashes = function_of(key), meta["hash_by_function_name"]
    found = [(meta["_mtime"], "present", code)] if code is not None else []
    ran_before = False
    for name, tree in olds:
        old_code = tree.get(module, {}).get("exit_code_by_key", {}).get(key)
        if old_code is None:
            continue
        ran_before = True
        if same_source(tree, module, fn, hashes):
            found.append((tree[module]["_mtime"], name, old_code))
    trees = dict(olds)
    for mtime, name, hand_code, where in hand.get(key, []):
        if where == "present":
            same = True
        elif where:
            same = same_source(trees[where], module, fn, hashes)
        else:  # where it ran is not known: only if every tree that has the function agrees with today's
            same = all(same_source(tree, module, fn, hashes) for _, tree in olds
                       if fn in tree.get(module, {}).get("hash_by_function_name", {}))
        if same:
            found.append((mtime, name, hand_code))
        else:
            ran_before = True
    return found, ran_before


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("present", type=Path)
    parser.add_argument("old", type=Path, nargs="*")
    parser.add_argument("--hand", nargs="*", default=[])
    parser.add_argument("--list", action="store_true")
    parser.add_argument("--survivors", action="store_true")
    parser.add_argument("--names", type=Path, help="write the stale and never-run mutants' names here")
    args = parser.parse_args()
    present = load(args.present)
    olds = [(str(root), load(root)) for root in args.old]
    hand: dict[str, list[tuple[float, str, int, str]]] = defaultdict(list)
    code_of = {"killed": 1, "survived": 0, "timeout": -24}
    for spec in args.hand:
        file, _, where = spec.partition("=")
        path = Path(file)
        for key, value in json.loads(path.read_text()).items():
            verdict = value[0] if isinstance(value, list) else value
            if verdict in code_of:
                hand[key].append((path.stat().st_mtime, f"hand:{path.name}", code_of[verdict], where))
    totals: Counter[str] = Counter()
    todo: dict[str, list[str]] = defaultdict(list)
    survivors: list[str] = []
    sources: Counter[str] = Counter()
    print(f"{'module':58} {'all':>5} {'kill':>5} {'T':>4} {'surv':>4} {'oth':>4} {'stale':>5} {'none':>5}")
    for module, meta in sorted(present.items()):
        counts: Counter[str] = Counter()
        hashes = meta["hash_by_function_name"]
        for key, code in meta["exit_code_by_key"].items():
            found, ran_before = verdicts(key, module, meta, code, olds, hand)
            if found:
                _, name, code = max(found)
                kind = KIND.get(code, "other")
                counts[{"killed": "kill", "timeout": "T", "survived": "surv"}.get(kind, "oth")] += 1
                sources[name] += 1
                if kind == "survived":
                    survivors.append(key)
            else:
                counts["stale" if ran_before else "none"] += 1
                todo[f"{key.rpartition('__mutmut_')[0]}__mutmut_* ({'stale' if ran_before else 'unstored'})"].append(key)
        totals.update(counts)
        totals["all"] += len(meta["exit_code_by_key"])
        print(f"{module:58} {len(meta['exit_code_by_key']):5} {counts['kill']:5} {counts['T']:4} {counts['surv']:4} "
              f"{counts['oth']:4} {counts['stale']:5} {counts['none']:5}")
    print(f"{'all':58} {totals['all']:5} {totals['kill']:5} {totals['T']:4} {totals['surv']:4} "
          f"{totals['oth']:4} {totals['stale']:5} {totals['none']:5}")
    print("verdicts taken from:", dict(sources))
    if args.list:
        for glob, keys in sorted(todo.items()):
            print(len(keys), glob)
    if args.names:
        args.names.write_text("".join(f"{key}\n" for keys in todo.values() for key in keys))
    if args.survivors:
        for key in sorted(survivors):
            print("survived", key)


if __name__ == "__main__":
    main()
