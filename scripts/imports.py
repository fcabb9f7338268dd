#!/usr/bin/env python3
"""The import graph of the engine's files: which file takes a name another defines.

Every path a file names (`use crate::a::B`, `super::B`, `crate::a::b::C` in code, outside
`#[cfg(test)]` modules) is resolved to the file that defines the name, through the re-exports
of `mod.rs` files (a re-export is not itself an import). Prints the circles of files that
import each other, directly or through others, and the imports from a stage of the data flow
to a later one; exits 1 when there is either.

    scripts/imports.py [--src src] [--json]
"""

import argparse
import json
import re
import sys
from pathlib import Path

# The data flow, first to last; a stage may import only from itself and earlier stages.
# Modules not listed (backend, tensor, alloc, sim, picture) are outside the flow.
STAGES = ["robot", "perception", "memory", "tokens", "model", "planner", "nav", "eval", "data", "cli"]

ITEM = re.compile(
    r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:unsafe\s+)?(?:async\s+)?"
    r"(?:fn|struct|enum|trait|const|static|type|union|mod)\s+([A-Za-z_][A-Za-z0-9_]*)",
    re.M,
)
MACRO = re.compile(r"macro_rules!\s*([A-Za-z_][A-Za-z0-9_]*)")
USE = re.compile(r"^\s*(pub(?:\([^)]*\))?\s+)?use\s+([^;]+);", re.M | re.S)
INLINE = re.compile(r"(?<![\w:])((?:[A-Za-z_][A-Za-z0-9_]*)(?:::[A-Za-z_][A-Za-z0-9_]*)+)")


def strip(text: str) -> str:
    """The file without comments, string and char literals and `#[cfg(test)]` modules."""
    text = re.sub(
        r'//[^\n]*|/\*.*?\*/|r(#*)".*?"\1|"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])\'',
        lambda m: '""' if m.group(0)[0] in "\"r" else ("\'_\'" if m.group(0)[0] == "\'" else ""),
        text,
        flags=re.S,
    )
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]\s*mod\s+\w+\s*\{", text):
        if m.start() < i:
            continue
        out.append(text[i : m.start()])
        depth, j = 1, m.end()
        while j < len(text) and depth:
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
        i = j
    out.append(text[i:])
    return "".join(out)


def expand(tree: str) -> list[str]:
    """`a::{b, c::{d, e}}` as ["a::b", "a::c::d", "a::c::e"]."""
    tree = re.sub(r"\s+", "", tree)
    if "{" not in tree:
        return [tree]
    head, rest = tree.split("{", 1)
    body = rest[: rest.rindex("}")]
    parts, depth, cur = [], 0, ""
    for ch in body:
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        depth += {"{": 1, "}": -1}.get(ch, 0)
        cur += ch
    parts.append(cur)
    return [head + p2 for p in parts if p for p2 in expand(p)]


class Crate:
    def __init__(self, src: Path):
        self.src = src
        self.files = {}  # module path tuple -> file
        for f in sorted(src.rglob("*.rs")):
            rel = f.relative_to(src).with_suffix("")
            parts = list(rel.parts)
            if parts == ["main"]:
                continue
            if parts[-1] in ("mod", "lib"):
                parts = parts[:-1]
            self.files[tuple(parts)] = f
        self.text = {m: strip(f.read_text()) for m, f in self.files.items()}
        self.defined = {
            m: set(ITEM.findall(t)) | set(MACRO.findall(t)) for m, t in self.text.items()
        }
        # Per module, its `use` paths: (name it binds, full path, whether re-exported).
        self.uses = {}
        for m, t in self.text.items():
            entries = []
            for vis, tree in USE.findall(t):
                for p in expand(tree):
                    alias = None
                    if re.search(r"\bas\b", p):
                        p, alias = [s.strip() for s in re.split(r"\bas\b", p)]
                    full = self.absolute(m, p)
                    if full is None:
                        continue
                    name = alias or full[-1]
                    entries.append((name, full, bool(vis)))
            self.uses[m] = entries

    def absolute(self, module, path: str):
        """The path from the crate root, or None for another crate's."""
        segs = [s for s in path.split("::") if s]
        if not segs:
            return None
        if segs[0] == "crate":
            return tuple(segs[1:])
        if segs[0] in ("super", "self"):
            base = list(module)
            while segs and segs[0] in ("super", "self"):
                if segs.pop(0) == "super":
                    base = base[:-1]
            return tuple(base + segs)
        # A path from a child module declared here (`use agent::X` in a mod.rs).
        if tuple(module) + (segs[0],) in self.files:
            return tuple(module) + tuple(segs)
        return None

    def resolve(self, path, seen=None):
        """The module whose file defines what `path` names."""
        seen = seen or set()
        if path in seen:
            return None
        seen.add(path)
        module = ()
        for i, seg in enumerate(path):
            if module + (seg,) in self.files:
                module = module + (seg,)
                continue
            if seg == "*" or seg in self.defined.get(module, ()):
                return module
            for name, full, _ in self.uses.get(module, ()):
                if name == seg:
                    return self.resolve(full + tuple(path[i + 1 :]), seen) or module
            return module
        return module

    def graph(self):
        edges = {m: set() for m in self.files}
        for m, t in self.text.items():
            paths = [full for _, full, reexport in self.uses[m] if not reexport]
            for hit in INLINE.findall(USE.sub("", t)):
                full = self.absolute(m, hit)
                if full is not None:
                    paths.append(full)
            for p in paths:
                target = self.resolve(p)
                if target is not None and target != m and target in self.files:
                    # Naming a child module's item through the path is not an import of the
                    # parent module on the way.
                    edges[m].add(target)
        return edges


def circles(edges):
    """The strongly connected components of more than one file (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(out)


def backwards(edges):
    """Imports from a stage to a later one: (file, imported file)."""
    stage = lambda m: STAGES.index(m[0]) if m and m[0] in STAGES else None
    out = []
    for m, targets in sorted(edges.items()):
        for t in sorted(targets):
            a, b = stage(m), stage(t)
            if a is not None and b is not None and b > a:
                out.append((m, t))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", type=Path, default=Path(__file__).resolve().parent.parent / "src")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    crate = Crate(args.src)
    edges = crate.graph()
    name = lambda m: str(crate.files[m].relative_to(args.src.parent))
    found = {
        "circles": [[name(m) for m in c] for c in circles(edges)],
        "backwards": [[name(a), name(b)] for a, b in backwards(edges)],
    }
    if args.json:
        print(json.dumps(found, indent=1))
    else:
        for c in found["circles"]:
            print("circle:", ", ".join(c))
        for a, b in found["backwards"]:
            print(f"against the flow: {a} imports {b}")
        print(f"{len(found['circles'])} circles, {len(found['backwards'])} imports against the flow")
    sys.exit(1 if found["circles"] or found["backwards"] else 0)


if __name__ == "__main__":
    main()
