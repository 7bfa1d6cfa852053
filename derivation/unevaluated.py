"""SymPy expressions rebuilt without evaluating their functions again.

SymPy evaluates a function whenever it is built: `Abs` of a sum, for one, runs `signsimp` over the
whole sum, and `Abs` of a sum holding another `Abs` runs it over the inner one again for every
sign it tries. On the control laws' surfaces, of thousands of tree nodes, that is seconds per
`Abs`, spent whenever an expression holding them is rebuilt (`xreplace`, `subs`, unpickling) and
giving an argument of another sign each time. The evaluation only chooses among equal forms (a
sign pulled out, a factor taken outside); this module skips it where the form is already chosen:

- `substitute` replaces subexpressions and rebuilds each function above them from its new
  arguments as it stands (sums, products and powers are built, and simplified, as usual), each
  distinct subexpression once;
- `dumps` pickles expressions so that `pickle.loads` rebuilds every sum, product, power and
  function from its stored arguments without evaluating it: the loaded expression is the stored
  one, node for node, and loading takes no SymPy simplification.
"""

from __future__ import annotations

import io
import pickle

import sympy as sp


def substitute(expr, mapping: dict):
    """`expr.xreplace(mapping)`, with every function above a replaced node rebuilt unevaluated."""
    done = {}

    def walk(node):
        if node in mapping:
            return mapping[node]
        if not node.args:
            return node
        if node in done:
            return done[node]
        args = tuple(walk(a) for a in node.args)
        if args == node.args:
            result = node
        elif isinstance(node, sp.Function):
            result = node.func(*args, evaluate=False)
        else:
            result = node.func(*args)
        done[node] = result
        return result

    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(walk)
    return walk(expr)


def _rebuild(cls, args):
    """``cls(*args)`` as stored: not evaluated (see the module docstring)."""
    return cls(*args, evaluate=False)


_UNEVALUATED = (sp.Add, sp.Mul, sp.Pow, sp.Function)


class _Pickler(pickle.Pickler):
    def reducer_override(self, obj):
        if isinstance(obj, _UNEVALUATED) and isinstance(obj, sp.Basic) and obj.args:
            return _rebuild, (type(obj), obj.args)
        return NotImplemented


def dumps(obj) -> bytes:
    """`pickle.dumps` of `obj`, its SymPy sums, products, powers and functions to be rebuilt
    unevaluated by `pickle.loads`."""
    stream = io.BytesIO()
    _Pickler(stream, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return stream.getvalue()
