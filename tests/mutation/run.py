"""``make mutation``: mutmut over the package's computational core, then its score.

Usage (from the repository root, with the ``mutation`` extra installed)::

    .venv/bin/python tests/mutation/run.py [--max-children N]   # mutate, test, report
    .venv/bin/python tests/mutation/run.py --module forces       # one module (repeatable)
    .venv/bin/python tests/mutation/run.py --report              # report the last run only

Configuration is ``[tool.mutmut]`` in ``pyproject.toml`` (which modules, which tests);
the survivors judged equivalent (no behaviour changes) are listed with their reasons in
``tests/mutation/equivalent.md``. The report prints, per module, the mutants made, killed,
survived (and whether a survivor is listed as equivalent), the score
``killed / (made - equivalent)``, and the diff of every survivor not yet explained.
It exits non-zero when an unexplained mutant survives or the score is under 90 %.

Why a wrapper: the labels of ``sympy.physics.mechanics`` objects (``ReferenceFrame("N")``)
are not mutated (see ``LABEL_CALLS``), and mutmut 3 mutates only undecorated functions
(and ``staticmethod`` / ``classmethod``), because it copies a function for each mutant
and a copied decorator may
have side effects. In this package the physics sits in ``@property`` getters
(``VTOLParams.inertia``, ``hover_rotor_forces`` ...) and the sympy derivation in
``@functools.cache`` functions, which mutmut would silently leave out. Both decorators are
free of side effects, so this wrapper lets mutmut mutate them: ``@property`` stays on the
trampoline (the function mutmut puts in place of the original, which dispatches to the
active mutant) and is dropped from the copies; ``@functools.cache`` goes on each copy, so
that every call passes the trampoline and is recorded. The original's cached results
(the derivation takes seconds) are kept from the stats pass into every mutant's process,
except those a mutant could change (:class:`CacheReset`), so a mutant is never masked by
a result the original code cached.

Speed (``make mutation`` must fit in 30 minutes on 2 cores): the stats pass does not
re-derive the equations for every test (:func:`propagate_cached_calls`), mutmut's second
pass over the clean code is skipped after a stats pass (it ran the same tests on the same
code), and only the unit tests of the core run (``[tool.mutmut]``).

The patch touches mutmut internals, so the ``mutation`` extra pins mutmut's version; the
wrapper refuses to run with another version rather than give a wrong score.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter, defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EQUIVALENT = ROOT / "tests" / "mutation" / "equivalent.md"
#: The mutmut version whose internals :func:`patch_mutmut` was written against.
MUTMUT_VERSION = "3.8.1"
#: Decorators without side effects, whose functions mutmut may copy (by the trailing name,
#: so ``functools.cache`` and ``cache`` both match).
COPYABLE_DECORATORS = frozenset({"property", "cache"})
#: Of those, the caches: they go on the copies (the original and each mutant), not on the
#: trampoline, so that every call passes the trampoline and is recorded (see
#: :func:`patch_mutmut`).
CACHE_DECORATORS = frozenset({"cache"})
#: Calls whose first argument only labels a sympy.physics.mechanics object (a frame, point,
#: body): mutating that string ("N" -> "XXNXX") changes no result, so it is not mutated.
LABEL_CALLS = frozenset({"ReferenceFrame", "orientnew", "Point", "locatenew", "RigidBody",
                         "Particle"})
#: The score the issue asks for (killed / (made - equivalent)).
TARGET_SCORE = 0.90


def _decorator_name(decorator) -> str:
    import libcst as cst

    expr = decorator.decorator
    while isinstance(expr, cst.Call):
        expr = expr.func
    if isinstance(expr, cst.Attribute):
        return expr.attr.value
    return getattr(expr, "value", "")


def _call_name(func) -> str:
    import libcst as cst

    return func.attr.value if isinstance(func, cst.Attribute) else getattr(func, "value", "")


def _copyable(function) -> bool:
    return len(function.decorators) == 1 and _decorator_name(function.decorators[0]) in \
        COPYABLE_DECORATORS


def patch_mutmut(collect_once: bool = True) -> None:
    """Let mutmut mutate ``@property`` and ``@functools.cache`` functions (see module doc).

    ``collect_once``: the mutants' tests run in the tests collected once
    (:class:`CollectedTests`), not through a ``pytest.main`` per mutant.
    """
    from importlib.metadata import version

    found = version("mutmut")
    if found != MUTMUT_VERSION:
        raise SystemExit(
            f"tests/mutation/run.py patches mutmut {MUTMUT_VERSION}, but mutmut {found} is "
            f"installed: pip install -e '.[mutation]' (pyproject.toml pins it)"
        )
    import libcst as cst
    from mutmut.mutation import file_mutation as fm

    skip = fm.MutationVisitor._skip_node_and_children

    def skip_node_and_children(self, node):
        labels = self.__dict__.setdefault("_vtolbook_labels", set())
        if id(node) in labels:
            return True
        if (isinstance(node, cst.Call) and node.args
                and _call_name(node.func) in LABEL_CALLS
                and isinstance(node.args[0].value, cst.SimpleString)):
            labels.add(id(node.args[0].value))
        if isinstance(node, cst.FunctionDef) and _copyable(node):
            # mutmut's own rules for functions, without the one against decorators
            position = self.get_metadata(fm.PositionProvider, node, None)
            if position and position.start.line in self._ignored_node_lines:
                self.ignored_functions.add(node.name.value)
                return True
            return node.name.value in fm.NEVER_MUTATE_FUNCTION_NAMES
        return skip(self, node)

    arrange = fm.function_trampoline_arrangement

    def function_trampoline_arrangement(function, mutants, class_name):
        if not _copyable(function):
            return arrange(function, mutants, class_name)
        bare = function.with_changes(decorators=[])
        declarations, methods, assignments, names = arrange(bare, mutants, class_name)
        trampoline, copies = methods[0], list(methods[1:])
        if _decorator_name(function.decorators[0]) in CACHE_DECORATORS:
            # the trampoline stays bare and each copy gets its own cache: every call is
            # recorded, the original's results are cached once for all the forked mutant
            # runs, and a mutant's cache starts empty in its own process
            copies = [copy.with_changes(decorators=function.decorators) for copy in copies]
        else:
            # a property: the copies are plain functions, the trampoline keeps the
            # decorator outside mutmut's own
            trampoline = trampoline.with_changes(
                decorators=[*function.decorators, *trampoline.decorators])
        return declarations, [trampoline, *copies], assignments, names

    fm.MutationVisitor._skip_node_and_children = skip_node_and_children
    fm.function_trampoline_arrangement = function_trampoline_arrangement
    _patch_caches_and_passes(collect_once)


# ------------------------------------------------------------------- caches and passes
#: Set by :func:`_patch_caches_and_passes`: whether this process collected the stats
#: afresh (then the clean pass is redundant), and ``{function: cached functions above it}``.
_RUN = {"stats_collected": False, "cached_above": {}, "collected": None}


def cached_functions() -> set[str]:
    """Mangled names (``vtolbook.mechanics.x_derivation``) of the mutated cached functions.

    Read from the sources listed in ``only_mutate``: a function (or method) whose only
    decorator is one of :data:`CACHE_DECORATORS`.
    """
    import ast
    import fnmatch
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    names = set()
    for path in sorted(ROOT.glob("vtolbook/**/*.py")):
        relative = path.relative_to(ROOT).as_posix()
        if not any(fnmatch.fnmatch(relative, p) for p in config.get("only_mutate", ["*"])):
            continue
        module = relative.removesuffix(".py").replace("/", ".")
        tree = ast.parse(path.read_text(encoding="utf-8"))
        scopes = [(None, tree.body)] + [(node.name, node.body) for node in tree.body
                                         if isinstance(node, ast.ClassDef)]
        for class_name, body in scopes:
            for node in body:
                if not isinstance(node, ast.FunctionDef) or len(node.decorator_list) != 1:
                    continue
                decorator = node.decorator_list[0]
                while isinstance(decorator, ast.Call):
                    decorator = decorator.func
                name = getattr(decorator, "attr", getattr(decorator, "id", ""))
                if name in CACHE_DECORATORS:
                    prefix = f"x\u01c1{class_name}\u01c1" if class_name else "x_"
                    names.add(f"{module}.{prefix}{node.name}")
    return names


def propagate_cached_calls(tests_by_function: dict, callers_by_function: dict,
                           cached: set[str]) -> dict[str, set[str]]:
    """Give every function below a cached one the tests of the cached one; return the ancestry.

    The caches of the original functions are not emptied between the tests of the stats
    pass (the sympy derivation would run again for every test that needs it), so a test
    that meets a cached result reaches the cached function's trampoline but none of the
    functions it called the first time. Those tests would reach them with an empty cache,
    as they have under a mutant of one of them (see :class:`CacheReset`), so they are added
    to each function reachable from the cached one through the call edges mutmut recorded
    (``callers_by_function``: function -> the mutated functions it was called from).

    Returns ``{function: the cached functions it lies below}``, for functions that lie
    below at least one.
    """
    callees: dict[str, set[str]] = defaultdict(set)
    for function, callers in callers_by_function.items():
        for caller in callers:
            if caller:
                callees[caller].add(function)
    cached_above: dict[str, set[str]] = defaultdict(set)
    for top in cached:
        seen, todo = set(), list(callees.get(top, ()))
        while todo:
            function = todo.pop()
            if function in seen:
                continue
            seen.add(function)
            todo.extend(callees.get(function, ()))
        for function in seen:
            cached_above[function].add(top)
            tests_by_function[function] |= set(tests_by_function.get(top, ()))
    return dict(cached_above)


def _patch_caches_and_passes(collect_once: bool) -> None:
    """The cache-aware stats pass, no redundant clean pass, the per-mutant cache reset, and
    (``collect_once``) the tests collected once for all the mutants' runs."""
    import mutmut.__main__ as mm
    from mutmut.runners.harness import PytestRunner
    from mutmut.state import state
    from mutmut.stats import save_stats
    from mutmut.workers.isolation import ForkRunner

    run_stats_collection = mm.run_stats_collection

    def run_stats_collection_marked(runner, tests=None):
        run_stats_collection(runner, tests)
        _RUN["stats_collected"] = True

    collect_or_load_stats = mm.collect_or_load_stats

    def collect_or_load_stats_propagated(runner, **kwargs):
        collect_or_load_stats(runner, **kwargs)
        _RUN["cached_above"] = propagate_cached_calls(
            state().tests_by_mangled_function_name, state().function_dependencies,
            cached_functions())
        save_stats()

    run_clean_tests = ForkRunner.run_clean_tests

    def run_clean_tests_unless_done(self, tests):
        # the stats pass has just run these tests on the same code and failed on any test
        # that failed; a second run (minutes) would only repeat it
        return 0 if _RUN["stats_collected"] else run_clean_tests(self, tests)

    execute_pytest = PytestRunner.execute_pytest

    def execute_pytest_with_reset(self, params, **kwargs):
        kwargs["plugins"] = [*kwargs.get("plugins", ()), CacheReset()]
        return execute_pytest(self, params, **kwargs)

    startup = ForkRunner.startup

    def startup_collecting_once(self):
        # in the parent, after the stats pass and before the first mutant's fork
        _RUN["collected"] = CollectedTests(self.test_runner)
        startup(self)

    run_tests = PytestRunner.run_tests

    def run_tests_collected(self, *, mutant_name, tests):
        collected = _RUN.get("collected")
        if collected is None or not collected.has(tests):
            return run_tests(self, mutant_name=mutant_name, tests=tests)
        return collected.run(mutant_name, cache_reset_last(mutant_name, list(tests)))

    mm.run_stats_collection = run_stats_collection_marked
    mm.collect_or_load_stats = collect_or_load_stats_propagated
    ForkRunner.run_clean_tests = run_clean_tests_unless_done
    PytestRunner.execute_pytest = execute_pytest_with_reset
    if collect_once:
        ForkRunner.startup = startup_collecting_once
        PytestRunner.run_tests = run_tests_collected


def cache_reset_last(mutant: str, tests: list[str]) -> list[str]:
    """``tests`` (fastest first), those that reach a cache this mutant empties moved last.

    The stats pass timed those tests with the cached results of the original code (the
    sympy derivation: 0.4 ms for a test that reads ``hover_jacobians``), but under a mutant
    below the cache they compute it again, with the mutant: 40 s for
    ``hover_operating_point`` returning a tilted state. A test that reaches the mutated
    function without the cache (a direct check) runs first and fails in milliseconds. The
    same tests run; a survivor still runs all of them.
    """
    from mutmut.state import state

    above = _RUN["cached_above"].get(mutant.partition("__mutmut_")[0], ())
    if not above:
        return tests
    by_function = state().tests_by_mangled_function_name
    recomputing = set().union(*(by_function.get(name, ()) for name in above))
    return ([t for t in tests if t not in recomputing]
            + [t for t in tests if t in recomputing])


class CollectedTests:
    """The selected tests, collected once in the parent; each mutant's fork runs its share.

    mutmut runs a mutant's tests with ``pytest.main([...test ids])`` in the forked child:
    pytest configures itself, loads its plugins and collects the test files again, about
    0.6 s of CPU per mutant on this machine (the tests of a killed mutant often take 0.01 s),
    so most of a run went to pytest's start-up. Here the parent configures pytest and
    collects the same selection once (the same arguments, in ``mutants/``, with output
    capture off: the child's output goes to /dev/null); a child then runs its tests through
    pytest's own per-test protocol (``pytest_runtest_protocol``: fixtures, warnings filters,
    the same reports), fastest first, and stops at the first failure: 0.014 s of CPU for a
    one-test mutant. A test id the parent did not collect sends the mutant down mutmut's
    own path.
    """

    def __init__(self, runner) -> None:
        import contextlib
        import io
        import os

        from _pytest.config import _prepareconfig
        from _pytest.main import Session

        self.failed = False
        self.reset = CacheReset()
        # mutmut's own arguments of a mutant's run (execute_pytest, _pytest_args_regular_run),
        # with no traceback and no output capture
        args = ["--rootdir=.", "--tb=no", "--capture=no", *runner._pytest_args_regular_run([]),
                *runner._pytest_add_cli_args]
        here = os.getcwd()
        os.chdir(ROOT / "mutants")
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                config = _prepareconfig(args, plugins=[self.reset, self])
                config._do_configure()
                session = Session.from_config(config)
                config.hook.pytest_sessionstart(session=session)
                session.perform_collect()
        finally:
            os.chdir(here)
        self.session = session
        self.items = {item.nodeid: item for item in session.items}

    def has(self, tests) -> bool:
        """Whether every test id was collected here."""
        return all(test in self.items for test in tests)

    def pytest_runtest_logreport(self, report) -> None:
        if report.failed:
            self.failed = True

    def run(self, mutant: str, tests) -> int:
        """Run ``tests`` (ids, in order) for ``mutant``: 1 at the first failure, else 0."""
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        os.chdir(ROOT / "mutants")
        if "__mutmut_" in mutant:
            self.reset._clear(mutant)
        items = [self.items[test] for test in tests]
        hook = self.session.config.hook
        for item, nextitem in zip(items, [*items[1:], None], strict=True):
            hook.pytest_runtest_protocol(item=item, nextitem=nextitem)
            if self.failed:
                return 1
        return 0


class CacheReset:
    """pytest plugin: the package's caches, emptied where a result could hide a mutant.

    mutmut runs each mutant's tests in a process forked from the one that ran the stats
    pass, so the caches hold what the original code computed.

    * Caches of functions mutmut does not mutate (``functools.lru_cache`` in
      ``controllers`` and ``design``) are emptied before every test of the stats pass (so
      each test is recorded reaching what the cached function calls) and once before a
      mutant's tests.
    * The mutated cached functions (the sympy derivation in ``mechanics``) keep their
      original results, except those that lie above the mutant's function: the stats pass
      recorded which (:func:`propagate_cached_calls`); only those are emptied, once, before
      the mutant's tests. A mutant of a cached function has a cache of its own, empty.
    """

    @staticmethod
    def _caches():
        """Yield ``(name, function)`` for every cached function of the package."""
        for module_name, module in list(sys.modules.items()):
            if module is None or module_name.split(".")[0] != "vtolbook":
                continue
            namespaces = [vars(module)] + [vars(v) for v in vars(module).values()
                                           if isinstance(v, type)
                                           and v.__module__ == module_name]
            for namespace in namespaces:
                for value in list(namespace.values()):
                    if callable(getattr(value, "cache_clear", None)):
                        yield f"{module_name}.{value.__name__}", value

    def _clear(self, mutant: str) -> None:
        if mutant == "stats":
            above = set()
        else:
            function = mutant.partition("__mutmut_")[0]
            above = {f"{name}__mutmut_orig" for name in _RUN["cached_above"].get(function, ())}
        for name, function in self._caches():
            if "__mutmut_" not in name or name in above:
                function.cache_clear()

    @staticmethod
    def _mutant() -> str:
        from mutmut.mutation.trampoline import get_mutant_under_test

        return get_mutant_under_test()

    def pytest_sessionstart(self, session) -> None:
        mutant = self._mutant()
        if "__mutmut_" in mutant:
            self._clear(mutant)

    def pytest_runtest_setup(self, item) -> None:
        if self._mutant() == "stats":
            self._clear("stats")


# ------------------------------------------------------------------------------- report
def equivalent_mutants() -> dict[str, str]:
    """Return ``{mutant name: reason}`` from ``equivalent.md`` (lines ``- `name`: reason``)."""
    if not EQUIVALENT.exists():
        return {}
    pattern = re.compile(r"^- `([^`]+)`\s*[:\u2014-]\s*(.+)$")
    listed = {}
    for line in EQUIVALENT.read_text(encoding="utf-8").splitlines():
        match = pattern.match(line.strip())
        if match:
            listed[match.group(1)] = match.group(2).strip()
    return listed


def module_of(mutant: str) -> str:
    """``vtolbook.params.xǁVTOLParamsǁinertia__mutmut_3`` -> ``vtolbook.params``."""
    return mutant.split(".x_")[0].split(".xǁ")[0]


def mutant_statuses() -> tuple[dict[str, str], dict[str, Path]]:
    """Return ``{mutant: status}`` and ``{mutant: source path}`` from ``mutants/*.py.meta``."""
    from mutmut.stats import status_by_exit_code

    statuses, paths = {}, {}
    for meta in (ROOT / "mutants").rglob("*.py.meta"):
        source = meta.relative_to(ROOT / "mutants").with_suffix("")  # vtolbook/x.py
        data = json.loads(meta.read_text())
        for name, code in data.get("exit_code_by_key", {}).items():
            statuses[name] = status_by_exit_code[code]
            paths[name] = source
    return statuses, paths


def show(mutant: str, path: Path) -> str:
    """The mutant's diff against the original function (mutmut's own ``show``, in-process)."""
    import os

    from mutmut.mutation.diff_apply import get_diff_for_mutant

    os.chdir(ROOT)
    diff = get_diff_for_mutant(mutant, path=path)
    return "\n".join(line for line in diff.splitlines() if line[:1] in "-+@"
                     and not line.startswith(("---", "+++")))


def report(modules: list[str] | None = None) -> int:
    """Print the score per module and every unexplained survivor; return the exit status.

    ``modules`` (``["forces", ...]``): only these modules' mutants.
    """
    statuses, paths = mutant_statuses()
    listed = equivalent_mutants()
    if modules:
        wanted = {_module_name(m) for m in modules}
        statuses = {n: s for n, s in statuses.items() if module_of(n) in wanted}
        listed = {n: r for n, r in listed.items() if module_of(n) in wanted}
    if not statuses:
        print("no mutmut results in mutants/: run `make mutation` first")
        return 2
    per_module: dict[str, Counter] = defaultdict(Counter)
    unexplained: list[str] = []
    for name, status in sorted(statuses.items()):
        counts = per_module[module_of(name)]
        counts["made"] += 1
        if status in ("killed", "timeout", "caught by type check"):
            counts["killed"] += 1
        elif status == "not checked":  # listed or not: nothing is known about it yet
            counts["not run"] += 1
        elif name in listed:
            counts["equivalent"] += 1
        else:
            counts[status] += 1
            unexplained.append(name)
    stale = sorted(set(listed) - {n for n, s in statuses.items() if s not in ("killed",)})
    columns = ("made", "killed", "equivalent", "survived", "no tests", "not run")
    header = f"{'module':22}" + "".join(f"{c:>11}" for c in columns) + f"{'score':>8}"
    print("\nmutation score = killed / (made - equivalent - not run); timeouts count as killed")
    print(header)
    print("-" * len(header))
    total = Counter()
    for module, c in sorted(per_module.items()):
        total.update(c)
        print(f"{module:22}" + "".join(f"{c[k]:11d}" for k in columns) + _score_text(c))
    print("-" * len(header))
    print(f"{'total':22}" + "".join(f"{total[k]:11d}" for k in columns) + _score_text(total))
    if unexplained:
        print(f"\n{len(unexplained)} mutants survived and are not listed as equivalent in "
              f"{EQUIVALENT.relative_to(ROOT)} (kill each with a test, or list it there "
              "with the reason):")
        for name in unexplained:
            print(f"\n## {name} ({statuses[name]})\n{show(name, paths[name])}")
    if stale:
        print(f"\nlisted as equivalent but killed or gone (remove from "
              f"{EQUIVALENT.relative_to(ROOT)}): {', '.join(stale)}")
    if total["not run"]:
        print(f"\n{total['not run']} mutants not run yet (the run was interrupted): "
              "`make mutation` continues where it stopped")
    ok = not unexplained and not total["not run"] and _score(total) >= TARGET_SCORE
    print(f"\nscore {_score(total):.1%} (target {TARGET_SCORE:.0%}); "
          f"{len(unexplained)} unexplained survivors: {'OK' if ok else 'FAIL'}")
    return 0 if ok else 1


def _score_text(c: Counter) -> str:
    """The score column: ``n/a`` for a module none of whose mutants has run yet."""
    return f"{_score(c):8.1%}" if c["made"] - c["equivalent"] - c["not run"] else f"{'n/a':>8}"


def _score(c: Counter) -> float:
    relevant = c["made"] - c["equivalent"] - c["not run"]
    return c["killed"] / relevant if relevant else 1.0


def _module_name(module: str) -> str:
    """``forces`` or ``vtolbook.forces`` -> ``vtolbook.forces``."""
    return module if module.startswith("vtolbook.") else f"vtolbook.{module}"


def restrict_to_modules(modules: list[str]) -> None:
    """Make mutmut run only the mutants of these modules, keeping the results it has.

    (mutmut's own filter, mutant names or globs on its command line, runs every matching
    mutant again even if it has a result.)
    """
    import mutmut.__main__ as mm

    wanted = {_module_name(m) for m in modules}
    collect = mm.collect_source_file_mutation_data

    def collect_in_modules(*, mutant_names):
        mutants, by_path = collect(mutant_names=mutant_names)
        if not mutant_names:
            mutants = [m for m in mutants if module_of(m[1]) in wanted]
        return mutants, by_path

    mm.collect_source_file_mutation_data = collect_in_modules


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--report", action="store_true", help="only report the last run")
    parser.add_argument("--max-children", type=int, default=2, help="parallel mutant runs")
    parser.add_argument("--module", action="append", default=[], metavar="NAME",
                        help="only this module's mutants (params, forces, ...; repeatable); "
                             "their results are kept and the run continues where it stopped")
    parser.add_argument("--pytest-main", action="store_true",
                        help="run each mutant's tests with mutmut's own pytest.main per mutant "
                             "(slower; to compare with the tests collected once)")
    parser.add_argument("mutants", nargs="*",
                        help="only these mutants (names or globs), run again even if they "
                             "have a result")
    args = parser.parse_args(argv)
    known = set(_core_modules())
    unknown = [m for m in args.module if _module_name(m) not in known]
    if unknown:
        parser.error(f"--module {unknown[0]!r} is not mutated; choose from "
                     f"{', '.join(sorted(m.split('.')[-1] for m in known))}")
    if not args.report:
        patch_mutmut(collect_once=not args.pytest_main)
        if args.module:
            restrict_to_modules(args.module)
        from mutmut.__main__ import cli

        try:
            cli.main(["run", "--max-children", str(args.max_children), *args.mutants],
                     standalone_mode=False)
        except SystemExit as stop:  # mutmut exits on its own errors
            if stop.code:
                return int(stop.code)
    return report(args.module)


def _core_modules() -> list[str]:
    """The modules ``only_mutate`` lists (``vtolbook.forces``, ...)."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    return [p.removesuffix(".py").replace("/", ".") for p in config["only_mutate"]]


if __name__ == "__main__":
    sys.exit(main())
