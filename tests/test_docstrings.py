"""Every public function and method in src/buccalmass has a numpydoc docstring.

The rule (BRIEF's shared docstring rule, read from the source with :mod:`ast`, nothing imported):

- **Which functions.** In every module of ``src/buccalmass`` whose dotted path has no part
  starting with a single underscore (``__init__.py`` and ``__main__.py`` count): the top-level
  ``def`` statements whose name does not start with ``_``, and the methods of the top-level
  classes whose name does not start with ``_`` (also ``@property`` getters; a property's
  ``setter``/``deleter`` and ``@overload`` stubs are left out). Closures and other dunder
  methods are left out; a class's ``__init__`` is in when it takes parameters, and may document
  them in its own docstring or in the class's ``Parameters`` section (the numpydoc habit).
  Typer command callbacks and numba-compiled (``@njit``) functions are ordinary ``def``
  statements and count.
- **What each has.** A docstring with a one-line summary. When its signature has parameters
  (``self``/``cls`` of a method excepted; ``*args``/``**kwargs`` written as ``*args`` and
  ``**kwargs``), a ``Parameters`` (or ``Other Parameters``) section with a numpydoc underline
  (``----------``) that names exactly those parameters (``a, b : float`` names two). A
  ``Returns`` section when its body (not counting nested functions, lambdas and classes) has a
  ``return <value>`` other than ``return None``, a ``Yields`` section when it has a ``yield``;
  neither for a property or ``__init__``. No warning from numpydoc's parser (a section it does
  not know, an underline of the wrong length).
- **Files not yet done.** The modules in :data:`PENDING` are documented on other branches; until
  those are merged their test is a non-strict xfail. Everything else is checked strictly.

How: the signatures and bodies come from :mod:`ast`; the docstrings are parsed by numpydoc's own
parser, :class:`numpydoc.docscrape.NumpyDocString` (a section is one only with its underline,
``a, b : type`` lines split into names, unknown section names warned about). numpydoc's
*validator* was considered and not used: :func:`numpydoc.validate.validate` imports every object
(importing this package's numba modules, the typer app and matplotlib for each of 500-odd
names), and its import-free variant (the pre-commit hook in ``numpydoc.hooks``) is a command-line
tool rather than a documented Python API, which visits closures and private names unless
configured by regular expressions and takes a function for a generator only when ``yield`` is a
statement of its top level, not inside a loop. The parser is the part of numpydoc that gives the
grammar; the rule above is a few lines of :mod:`ast` here, and its own known-answer tests
(``test_the_checker_*``) are below.

A failure lists ``file:line: function: what is missing``, one line per function.
"""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

import pytest
from numpydoc.docscrape import NumpyDocString

SRC = Path(__file__).resolve().parents[1] / "src" / "buccalmass"

# Files whose docstrings are written on other branches (each by the helper who owns the file):
# checked, but expected to fail (a non-strict xfail) until those branches are merged. The lead
# empties this set at merge, after which every file is checked strictly.
PENDING: set = set()


def _matches(rel: str, pattern: str) -> bool:
    """Whether module ``rel`` (``"sweeps/run.py"``) is ``pattern``: a file, or ``"folder/*"``."""
    return rel == pattern or (pattern.endswith("/*") and rel.startswith(pattern[:-1]))


def _is_pending(rel: str) -> bool:
    return any(_matches(rel, p) for p in PENDING)


def _public_module(rel: str) -> bool:
    parts = rel[: -len(".py")].split("/")
    return not any(p.startswith("_") and not (p.startswith("__") and p.endswith("__")) for p in parts)


def _modules() -> list[str]:
    return sorted(
        p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py") if _public_module(p.relative_to(SRC).as_posix())
    )


def _decorator_names(node: ast.FunctionDef | ast.AsyncFunctionDef) -> set[str]:
    names = set()
    for d in node.decorator_list:
        d = d.func if isinstance(d, ast.Call) else d
        if isinstance(d, ast.Attribute):
            names.add(d.attr)
        elif isinstance(d, ast.Name):
            names.add(d.id)
    return names


def _signature(node: ast.FunctionDef | ast.AsyncFunctionDef, method: bool) -> list[str]:
    a = node.args
    names = [x.arg for x in a.posonlyargs + a.args]
    if method and names and "staticmethod" not in _decorator_names(node) and names[0] in ("self", "cls"):
        names = names[1:]
    if a.vararg:
        names.append(f"*{a.vararg.arg}")
    names += [x.arg for x in a.kwonlyargs]
    if a.kwarg:
        names.append(f"**{a.kwarg.arg}")
    return names


def _own_nodes(node: ast.AST):
    """The nodes of a function's body, nested functions, lambdas and classes left out."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        yield child
        yield from _own_nodes(child)


def _returns_and_yields(node) -> tuple[bool, bool]:
    returns = yields = False
    for n in _own_nodes(node):
        if isinstance(n, ast.Return) and n.value is not None:
            returns |= not (isinstance(n.value, ast.Constant) and n.value.value is None)
        yields |= isinstance(n, (ast.Yield, ast.YieldFrom))
    return returns, yields


def _parse(doc: str) -> tuple[NumpyDocString | None, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            parsed = NumpyDocString(doc)
        except ValueError as e:  # numpydoc's parser refuses, e.g., a section given twice
            return None, [f"docstring does not parse ({e})"]
    return parsed, [f"numpydoc: {' '.join(str(w.message).split())}" for w in caught]


def _documented(parsed: NumpyDocString) -> list[str]:
    names = []
    for section in ("Parameters", "Other Parameters"):
        for p in parsed[section]:
            names += [n.strip() for n in p.name.split(",") if n.strip()]
    return names


def _problems(node, method: bool, class_doc: NumpyDocString | None) -> list[str]:
    """What the function ``node`` lacks under the rule of this module's docstring."""
    decorators = _decorator_names(node)
    is_init = node.name == "__init__"
    doc = ast.get_docstring(node)
    params = _signature(node, method)
    if is_init and class_doc is not None and not doc:
        parsed, problems = class_doc, []  # __init__'s parameters documented on its class
    elif not doc:
        return ["no docstring"]
    else:
        parsed, problems = _parse(doc)
        if parsed is None:
            return problems
        if not is_init and not "".join(parsed["Summary"]).strip():
            problems.append("no one-line summary")
    if params:
        documented = _documented(parsed)
        if is_init and not documented and class_doc is not None:
            documented = _documented(class_doc)
        if not documented:
            problems.append(f"no Parameters section (for {', '.join(params)})")
        else:
            missing = [p for p in params if p not in documented]
            extra = [p for p in documented if p not in params]
            if missing:
                problems.append(f"Parameters lacks {', '.join(missing)}")
            if extra:
                problems.append(f"Parameters names {', '.join(extra)}, not in the signature")
    if "property" not in decorators and not is_init:
        returns, yields = _returns_and_yields(node)
        if yields and not parsed["Yields"]:
            problems.append("no Yields section")
        elif returns and not yields and not parsed["Returns"]:
            problems.append("no Returns section")
    return problems


def _checked(tree: ast.Module):
    """(node, is_method, class docstring or None) for each function the rule covers."""
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
            yield node, node.name, False, None
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            cdoc = ast.get_docstring(node)
            class_doc = _parse(cdoc)[0] if cdoc else None
            for m in node.body:
                if not isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    continue
                if m.name.startswith("_") and not (m.name == "__init__" and _signature(m, True)):
                    continue
                if _decorator_names(m) & {"setter", "deleter", "overload"}:
                    continue
                yield m, f"{node.name}.{m.name}", True, class_doc


def check_source(source: str, rel: str) -> list[str]:
    """One line ``rel:line: name: problems`` per function of ``source`` that breaks the rule."""
    lines = []
    for node, name, method, class_doc in _checked(ast.parse(source)):
        problems = _problems(node, method, class_doc)
        if problems:
            lines.append(f"src/buccalmass/{rel}:{node.lineno}: {name}: {'; '.join(problems)}")
    return lines


def count(rel: str) -> tuple[int, int]:
    """(functions the rule covers, of which conforming) in module ``rel``."""
    tree = ast.parse((SRC / rel).read_text())
    nodes = list(_checked(tree))
    return len(nodes), sum(not _problems(n, m, c) for n, _, m, c in nodes)


@pytest.mark.parametrize(
    "rel",
    [
        pytest.param(
            rel,
            marks=pytest.mark.xfail(reason="documented on its owner's branch; PENDING is emptied at merge", strict=False)
            if _is_pending(rel)
            else (),
        )
        for rel in _modules()
    ],
)
def test_public_functions_have_numpydoc_docstrings(rel):
    lines = check_source((SRC / rel).read_text(), rel)
    assert not lines, f"{len(lines)} public function(s) without a complete numpydoc docstring:\n" + "\n".join(lines)


def test_pending_names_only_files_that_exist():
    modules = _modules()
    stale = sorted(p for p in PENDING if not any(_matches(m, p) for m in modules))
    assert not stale, f"PENDING names files that are not in src/buccalmass: {stale}"


# Known answers for the checker itself: each source breaks (or keeps) the rule in one way.
GOOD = '''
def f(x, *args, y=1, **kw):
    """Sum.

    Parameters
    ----------
    x, y : float
        Values [m].
    *args : float
        More [m].
    **kw : dict
        Options.

    Returns
    -------
    float
        Sum [m].
    """
    def inner():
        return 3
    return x
'''


def test_the_checker_accepts_a_complete_docstring():
    assert check_source(GOOD, "m.py") == []


@pytest.mark.parametrize(
    "source, expected",
    [
        ("def f(x):\n    return x\n", "f: no docstring"),
        ('def f(x, y):\n    """S.\n\n    Parameters\n    ----------\n    x : float\n        X.\n    """\n',
         "f: Parameters lacks y"),
        ('def f(x):\n    """S.\n\n    Parameters\n    ----------\n    x, z : float\n        X.\n    """\n',
         "f: Parameters names z, not in the signature"),
        ('def f(x):\n    """S.\n\n    Parameters\n    ---\n    x : float\n        X.\n    """\n',
         "no Parameters section (for x)"),
        ('def f():\n    """S."""\n    return 1\n', "f: no Returns section"),
        ('def f():\n    """S."""\n    for i in range(2):\n        yield i\n', "f: no Yields section"),
        ('class A:\n    """A."""\n    def m(self, a):\n        """S."""\n', "A.m: no Parameters section (for a)"),
        ('class A:\n    """A."""\n    def __init__(self, a):\n        pass\n', "A.__init__: no Parameters section (for a)"),
        ('def f():\n    """S.\n\n    Return\n    ------\n    int\n    """\n    return 1\n', "Unknown section Return"),
    ],
)
def test_the_checker_finds_each_kind_of_gap(source, expected):
    lines = check_source(source, "m.py")
    assert len(lines) == 1 and expected in lines[0], lines


@pytest.mark.parametrize(
    "source",
    [
        'def f():\n    """S."""\n    return\n',  # returns nothing
        'def f():\n    """S."""\n    return None\n',
        'def f():\n    """S."""\n    g = lambda: 1\n    def h():\n        return 2\n',  # nested returns
        'def _f(x):\n    return x\n',  # private
        'class _A:\n    def m(self, x):\n        return x\n',  # private class
        'class A:\n    """A."""\n    @property\n    def p(self):\n        """The p [m]."""\n        return 1\n'
        '    @p.setter\n    def p(self, v):\n        pass\n',
        'class A:\n    """A.\n\n    Parameters\n    ----------\n    a : int\n        A.\n    """\n'
        '    def __init__(self, a):\n        self.a = a\n    def __repr__(self):\n        return ""\n',
        'def outer():\n    """S."""\n    def inner(x):\n        return x\n',  # closures are not public
    ],
)
def test_the_checker_leaves_out_what_the_rule_leaves_out(source):
    assert check_source(source, "m.py") == []


if __name__ == "__main__":  # counts per module: python tests/test_docstrings.py
    total = ok = 0
    for rel in _modules():
        n, k = count(rel)
        total, ok = total + n, ok + k
        print(f"{k:4d}/{n:<4d} {'P ' if _is_pending(rel) else '  '}{rel}")
    print(f"{ok}/{total} conforming")
