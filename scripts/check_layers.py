#!/usr/bin/env python3
"""Check that the includes of src/ and kernels/ run only downward through the layers, with no circle.

    python3 scripts/check_layers.py [--root DIR] [--self-test]

The layers, top to bottom (CMakeLists.txt, "Library"):

    src/app/     the command line
    src/study/   sweeps, calibration, analysis, prediction, fits
    src/laws/    the scaling laws                 } side by side: neither includes the other
    src/engine/  the engine and the run driver    }
    kernels/     the Kokkos kernels (beneath engine/ only)
    src/io/      input, files and text (beneath all but kernels/)

and the generated headers of the build (sphshear_config.hpp, ...), which every layer may include. A file may
include its own layer and those beneath it that the table ALLOWED names. Every #include "..." of a file
under src/ names a header by its path below src/ ("io/config.hpp"), a header of kernels/ or a generated one by
its name ("types.hpp"); a header of kernels/ includes other headers of kernels/ by name. Besides, the modules
(a .hpp and its .cpp, or a lone file) must not include each other in a circle, within a layer too.

Exit status 0 when every include is allowed, 1 with one line per offending include (file:line, the include
and why), 2 for a bad command line. --self-test runs the check on small trees made for it, each with one
kind of fault, and fails unless each fault is found and a clean tree passes. Runs under /usr/bin/python3
without other packages (the test layers.includes of tests/CMakeLists.txt).
"""
import argparse
import os
import re
import sys
import tempfile

# Layer -> the layers its files may include (its own included).
ALLOWED = {
    "app": {"app", "study", "laws", "engine", "kernels", "io", "generated"},
    "study": {"study", "laws", "engine", "kernels", "io", "generated"},
    "laws": {"laws", "io", "generated"},
    "engine": {"engine", "kernels", "io", "generated"},
    "kernels": {"kernels", "generated"},
    "io": {"io", "generated"},
}
ORDER = ["app", "study", "laws", "engine", "kernels", "io", "generated"]
SOURCE_SUFFIXES = (".hpp", ".cpp", ".h")
INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"')
GENERATED = re.compile(r"\$\{CMAKE_CURRENT_BINARY_DIR\}/generated/([A-Za-z0-9_]+\.hpp)")


def allowed_text(layer):
    """"io/ includes only io/ and the generated headers"."""
    names = [layer] + [n for n in ORDER if n in ALLOWED[layer] and n != layer]
    shown = ["the generated headers" if n == "generated" else n + "/" for n in names]
    return f"{layer}/ includes only " + (", ".join(shown[:-1]) + " and " + shown[-1] if len(shown) > 1 else shown[0])


def generated_headers(root):
    """The headers the build generates (CMakeLists.txt writes them into BUILD/generated/)."""
    try:
        with open(os.path.join(root, "CMakeLists.txt"), encoding="utf-8") as f:
            return set(GENERATED.findall(f.read()))
    except OSError:
        return set()


def source_files(root):
    """(path relative to root, layer or None) of every source file under src/ and kernels/."""
    files = []
    for top in ("src", "kernels"):
        base = os.path.join(root, top)
        for dirpath, dirnames, filenames in os.walk(base):
            dirnames.sort()
            for name in sorted(filenames):
                if not name.endswith(SOURCE_SUFFIXES):
                    continue
                rel = os.path.relpath(os.path.join(dirpath, name), root).replace(os.sep, "/")
                parts = rel.split("/")
                if top == "kernels":
                    layer = "kernels" if len(parts) == 2 else None
                else:
                    layer = parts[1] if len(parts) == 3 and parts[1] in ALLOWED and parts[1] != "kernels" else None
                files.append((rel, layer))
    return files


def module_of(rel):
    """A module: a header and its source (src/io/run_file.hpp and .cpp are src/io/run_file)."""
    return os.path.splitext(rel)[0]


def check(root):
    """The problems of the tree at root, as lines "file:line: message"."""
    problems = []
    generated = generated_headers(root)
    files = source_files(root)
    known = {rel for rel, _ in files}
    layer_of = dict(files)
    edges = {}  # module -> {module: (file, line, include)}
    for rel, layer in files:
        if layer is None:
            where = "src/" if rel.startswith("src/") else "kernels/"
            problems.append(f"{rel}: not in a layer folder of {where} (layers: "
                            + ", ".join("src/" + n + "/" for n in ORDER if n not in ("kernels", "generated"))
                            + "; kernels/ holds its headers directly)")
            continue
        with open(os.path.join(root, rel), encoding="utf-8", errors="replace") as f:
            lines = f.read().split("\n")
        for number, text in enumerate(lines, start=1):
            m = INCLUDE.match(text)
            if not m:
                continue
            name = m.group(1)
            at = f"{rel}:{number}: #include \"{name}\""
            target = None
            if layer != "kernels" and "src/" + name in known:
                target = "src/" + name
            elif "/" not in name and "kernels/" + name in known:
                target = "kernels/" + name
            if target is not None:
                target_layer = layer_of[target]
                if target_layer is None:
                    continue  # reported as a file outside the layer folders
            elif "/" not in name and name in generated:
                target_layer = "generated"
            else:
                beside = os.path.normpath(os.path.join(os.path.dirname(rel), name)).replace(os.sep, "/")
                if layer != "kernels" and beside in known and beside.startswith("src/"):
                    problems.append(f"{at}: write the path below src/: #include \"{beside[len('src/'):]}\"")
                elif layer == "kernels" and "src/" + name in known:
                    problems.append(f"{at}: kernels/ includes src/ ({allowed_text('kernels')})")
                else:
                    problems.append(f"{at}: no such header in src/, kernels/ or the generated ones")
                continue
            if target_layer not in ALLOWED[layer]:
                problems.append(f"{at}: {layer}/ may not include {target_layer}/ ({allowed_text(layer)})")
            if target is not None and module_of(target) != module_of(rel):
                edges.setdefault(module_of(rel), {}).setdefault(module_of(target), at)
    problems += circles(edges)
    return problems


def circles(edges):
    """One problem per circle of modules: the strongly connected components with more than one module."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []
    counter = [0]

    def visit(v):  # Tarjan's algorithm
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, {})):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    problems = []
    for component in sorted(found):
        members = set(component)
        includes = [edges[a][b] for a in component for b in sorted(edges.get(a, {})) if b in members]
        problems.append("circular includes between " + ", ".join(component) + ":\n    " + "\n    ".join(includes))
    return problems


def self_test():
    """The check on small trees: a clean one passes, and each fault is found."""
    cmake = "configure_file(x ${CMAKE_CURRENT_BINARY_DIR}/generated/sphshear_config.hpp @ONLY)\n"
    clean = {
        "CMakeLists.txt": cmake,
        "kernels/types.hpp": "#pragma once\n",
        "kernels/math.hpp": '#pragma once\n#include "types.hpp"\n',
        "src/io/config.hpp": '#pragma once\n#include "sphshear_config.hpp"\n',
        "src/io/config.cpp": '#include "io/config.hpp"\n',
        "src/engine/run.hpp": '#pragma once\n#include "io/config.hpp"\n#include "math.hpp"\n',
        "src/laws/laws.hpp": '#pragma once\n#include "io/config.hpp"\n',
        "src/study/fit.hpp": '#pragma once\n#include "laws/laws.hpp"\n#include "engine/run.hpp"\n',
        "src/app/main.cpp": '#include "study/fit.hpp"\n#include "types.hpp"\n',
    }
    faults = {
        "an upward include": ("src/io/config.cpp", '#include "engine/run.hpp"\n', "io/ may not include engine/"),
        "an include across the side-by-side layers": ("src/laws/laws.hpp", '#include "engine/run.hpp"\n',
                                                      "laws/ may not include engine/"),
        "kernels/ including src/": ("kernels/math.hpp", '#include "io/config.hpp"\n', "kernels/ includes src/"),
        "a circle within a layer": ("src/io/config.cpp", '#include "io/other.hpp"\n', "circular includes"),
        "a header by its bare name": ("src/io/config.cpp", '#include "config.hpp"\n', 'write the path below src/'),
        "a header that does not exist": ("src/app/main.cpp", '#include "study/nothing.hpp"\n', "no such header"),
        "a file outside the layer folders": ("src/loose.cpp", "", "not in a layer folder"),
    }
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        def tree(name, extra):
            root = os.path.join(tmp, name)
            for rel, text in clean.items():
                path = os.path.join(root, rel)
                os.makedirs(os.path.dirname(path), exist_ok=True)
                with open(path, "w", encoding="utf-8") as f:
                    f.write(text + extra.get(rel, ""))
            for rel, text in extra.items():
                if rel not in clean:
                    path = os.path.join(root, rel)
                    os.makedirs(os.path.dirname(path), exist_ok=True)
                    with open(path, "w", encoding="utf-8") as f:
                        f.write(text)
            return root

        problems = check(tree("clean", {}))
        print(f"self-test: a clean tree: {'passes' if not problems else 'FAILS: ' + '; '.join(problems)}")
        failures += bool(problems)
        for k, (what, (rel, text, expected)) in enumerate(faults.items()):
            extra = {rel: text}
            if what == "a circle within a layer":
                extra["src/io/other.hpp"] = '#pragma once\n#include "io/config.hpp"\n'
            problems = check(tree(f"fault{k}", extra))
            ok = any(expected in p for p in problems)
            print(f"self-test: {what}: {'found' if ok else 'NOT FOUND'}" + (f" ({problems[0].splitlines()[0]})"
                                                                            if problems else ""))
            failures += not ok
    return failures


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--root", default=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        help="the source tree (default: the one this script is in)")
    parser.add_argument("--self-test", action="store_true", help="check the check on trees made with faults")
    args = parser.parse_args()
    if args.self_test:
        failures = self_test()
        print("self-test: " + ("passed" if failures == 0 else f"{failures} case(s) failed"))
        return 0 if failures == 0 else 1
    if not os.path.isdir(os.path.join(args.root, "src")):
        print(f"check_layers: {args.root} has no src/", file=sys.stderr)
        return 2
    problems = check(args.root)
    if problems:
        for p in problems:
            print(p)
        print(f"check_layers: {len(problems)} problem(s) with the includes "
              "(the layers from the top: app, study, then laws and engine side by side, kernels beneath engine, "
              "io beneath all but kernels)")
        return 1
    files = source_files(args.root)
    print(f"check_layers: {len(files)} files of src/ and kernels/, every include downward, no circle")
    return 0


if __name__ == "__main__":
    sys.exit(main())
