#!/usr/bin/env python3
"""The layering of metro's sources (docs/architecture.md), checked.

Every file of src/<stage>/ and include/metro/<stage>/ may include only its own stage and
the stages below it, in this order:

    core < accumulate < io < ingest < sampling < index < compare < run < answers < pipeline < cli

and no two files may include each other, directly or through others (a cycle). Exits 1,
naming each offending include, when either rule is broken; 0 otherwise.

    scripts/check_layering.py [SOURCE_DIR]
"""
import pathlib
import re
import sys

STAGES = ["core", "accumulate", "io", "ingest", "sampling", "index", "compare", "run", "answers", "pipeline", "cli"]
RANK = {s: i for i, s in enumerate(STAGES)}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.M)


def stage_of(root, path):
    rel = path.relative_to(root).parts
    if rel[0] == "include" and len(rel) > 3 and rel[1] == "metro":
        return rel[2]
    if rel[0] == "src" and len(rel) > 2:
        return rel[1]
    return None


def resolve(root, path, name):
    """The file an include names: metro/... in include/, stage/... in src/, or beside it."""
    for base in (root / "include", root / "src", path.parent):
        candidate = base / name
        if candidate.is_file():
            return candidate.resolve()
    return None


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parent.parent).resolve()
    files = [p.resolve() for d in ("src", "include") for p in (root / d).rglob("*") if p.suffix in (".h", ".cpp")]
    errors = []
    graph = {}
    for f in files:
        stage = stage_of(root, f)
        if stage is None:
            errors.append(f"{f.relative_to(root)}: not in a stage folder")
            continue
        if stage not in RANK:
            errors.append(f"{f.relative_to(root)}: unknown stage '{stage}' (add it to scripts/check_layering.py)")
            continue
        graph[f] = []
        for line_no, name in ((f.read_text().count("\n", 0, m.start()) + 1, m.group(1))
                              for m in INCLUDE.finditer(f.read_text())):
            target = resolve(root, f, name)
            if target is None:
                continue  # a generated or third-party header
            graph[f].append(target)
            other = stage_of(root, target)
            if other in RANK and RANK[other] > RANK[stage]:
                errors.append(f"{f.relative_to(root)}:{line_no}: {stage} includes \"{name}\" of the higher stage {other}")
    # Cycles: a depth-first search over the include graph.
    state = {}

    def visit(node, trail):
        state[node] = 1
        for nxt in graph.get(node, []):
            if state.get(nxt) == 1:
                cycle = trail[trail.index(nxt):] + [nxt] if nxt in trail else [node, nxt]
                errors.append("include cycle: " + " -> ".join(str(p.relative_to(root)) for p in cycle))
            elif nxt not in state:
                visit(nxt, trail + [nxt])
        state[node] = 2

    for f in graph:
        if f not in state:
            visit(f, [f])
    for e in errors:
        print(e)
    print(f"check_layering: {len(graph)} files, {sum(len(v) for v in graph.values())} includes, {len(errors)} problems")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
