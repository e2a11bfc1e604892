"""The code's own shape, as the README's layout promises it: short functions outside the kernels."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "ltlplan"
#: The longest function a reader should have to hold at once (numba kernels excepted: their
#: hot loops stay unrolled where a call would cost a step's time).
MAX_LINES = 80


def _is_kernel(node: ast.FunctionDef) -> bool:
    for deco in node.decorator_list:
        target = deco.func if isinstance(deco, ast.Call) else deco
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in ("njit", "jit", "vectorize", "guvectorize", "generated_jit"):
            return True
    return False


def _long_functions() -> list[str]:
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not _is_kernel(node):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_LINES:
                    long.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name} "
                                f"({lines} lines)")
    return long


def test_no_function_outside_the_kernels_is_over_80_lines():
    assert _long_functions() == []


def test_the_kernel_test_sees_decorated_functions():
    tree = ast.parse("@njit(cache=True)\ndef f():\n    pass\n\n@numba.njit\ndef g():\n    pass\n"
                     "\ndef h():\n    pass\n")
    kinds = {n.name: _is_kernel(n) for n in tree.body}
    assert kinds == {"f": True, "g": True, "h": False}
