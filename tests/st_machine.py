"""A small IEC 61131-3 machine for the exported function block, over blark's parse tree.

The exported Structured Text is parsed by blark (an independent grammar of the language)
and its parse tree translated here, statement by statement, into a Python function that
the tests call once per PLC cycle. Python's floats are IEEE-754 doubles, as ``LREAL`` is,
and Python evaluates each binary operation of the tree on its own (no fused multiply-add),
so a translated step computes what a PLC computes.

The translation is strict where a PLC compiler is: identifiers are case-insensitive and
declared once, every variable is declared before use, ``LREAL``, ``INT`` and ``BOOL`` are
never mixed without a conversion, constants and inputs are not assigned, a loop does not
assign its control variable, an array's bounds are integers or ``INT`` constants declared
before it, every array initialiser fills its array exactly, and every subscript is
checked against its array's bounds at run time. Anything else the tree holds (a function
call other than ``SQRT``, a structure, a ``CASE``, ``WHILE``) is refused, so that the
generator cannot drift into constructs the tests do not execute.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import itertools
import math
from collections.abc import Callable
from typing import Any

import lark
from blark import transform as tf
from blark.parse import BlarkStartingRule, parse_source_code

_BARE = (
    '                    | array_initial_element ( "," array_initial_element )*'
    "         -> bare_array_initialization\n"
)


def parser(*, bracketed_only: bool = True) -> lark.Lark:
    """blark's own grammar; by default without its TwinCAT bare array initialisers.

    blark accepts an array initialiser without brackets (``x : ARRAY[0..2] OF LREAL := 1,
    2, 3``) anywhere an element may stand, so ``[a, b, c]`` has as many parses as ways of
    grouping its elements, and its Earley parser spends time cubic in the list's length
    (two minutes for 200 elements). Without that one alternative the grammar is a subset of
    blark's, so what it parses blark parses too, into the same tree, in seconds.
    """
    text = (importlib.resources.files("blark") / "iec.lark").read_text()
    if bracketed_only:
        if _BARE not in text:
            raise AssertionError("blark's grammar changed: its bare initialiser is not found")
        text = text.replace(_BARE, "\n")
    return lark.Lark(
        text,
        parser="earley",
        maybe_placeholders=True,
        propagate_positions=True,
        start=[rule.name for rule in BlarkStartingRule],
    )


def parse_function_block(text: str, grammar: lark.Lark | None = None) -> tf.FunctionBlock:
    """The one function block of ``text``, parsed and transformed by blark."""
    result = parse_source_code(text, parser=grammar)
    if result.exception is not None:
        raise result.exception
    items = result.transform().items
    if len(items) != 1 or not isinstance(items[0], tf.FunctionBlock):
        raise AssertionError(f"expected one FUNCTION_BLOCK, found {items!r}")
    return items[0]


_KINDS = {"LREAL": "LREAL", "INT": "INT", "BOOL": "BOOL"}
_ARITHMETIC = {"+", "-", "*", "/"}
_COMPARISON = {"<": "<", ">": ">", "<=": "<=", ">=": ">=", "=": "==", "<>": "!="}
_LOGIC = {"AND": "and", "OR": "or", "XOR": "!="}


@dataclasses.dataclass
class _Variable:
    kind: str  # LREAL, INT or BOOL
    section: str  # input, output, var, constant
    shape: tuple[tuple[int, int], ...] = ()  # (low, high) per dimension
    value: Any = None  # the constant's initial value

    @property
    def size(self) -> int:
        return math.prod(high - low + 1 for low, high in self.shape)


def _name(token: Any) -> str:
    return str(token).lower()


def _integer(node: Any, constants: dict[str, _Variable] | None = None) -> int:
    """An integer literal, or (with ``constants``) an ``INT`` constant declared before."""
    if isinstance(node, tf.Integer) and node.type_name is None:
        return int(str(node.value))
    if isinstance(node, tf.UnaryOperation) and str(node.op) == "-":
        return -_integer(node.expr, constants)
    if constants is not None and isinstance(node, tf.SimpleVariable):
        found = constants.get(_name(node.name))
        if found is None or found.section != "constant" or found.kind != "INT" or found.shape:
            raise AssertionError(f"{node.name} is no INT constant declared before its use")
        return int(found.value)
    raise AssertionError(f"expected an integer literal, found {node!r}")


def _flatten(node: Any) -> list[Any]:
    """The elements of an array initialiser, nested lists and repetitions expanded."""
    if isinstance(node, tf.ArrayInitialization):
        return [item for element in node.elements for item in _flatten(element)]
    if isinstance(node, tf.ArrayInitialElement):
        values = _flatten(node.element)
        return values * (1 if node.count is None else _integer(node.count))
    return [node]


class Machine:
    """A function block instance: its memory and its translated body.

    Parameters
    ----------
    block : blark.transform.FunctionBlock
        The parsed function block.
    """

    def __init__(self, block: tf.FunctionBlock) -> None:
        self.name = str(block.name)
        self.variables: dict[str, _Variable] = {}
        for declarations in block.declarations:
            section = self._section(declarations)
            for item in declarations.items:
                self._declare(item, section)
        self.memory: dict[str, Any] = {}
        for name, variable in self.variables.items():
            zero = {"LREAL": 0.0, "INT": 0, "BOOL": False}[variable.kind]
            if variable.section == "constant":
                self.memory[name] = variable.value
            elif variable.shape:
                self.memory[name] = [zero] * variable.size
            else:
                self.memory[name] = zero
        self._loops = itertools.count()
        lines = ["def body(s, _at):"]
        self._statements(block.body, 1, lines, frozenset())
        namespace: dict[str, Any] = {"_divide": _divide, "_sqrt": _sqrt}
        exec(compile("\n".join(lines) + "\n    return\n", f"<{self.name}>", "exec"), namespace)
        self._body: Callable[..., None] = namespace["body"]
        self.source = "\n".join(lines)

    # -- declarations --------------------------------------------------------------------

    @staticmethod
    def _section(declarations: Any) -> str:
        if isinstance(declarations, tf.InputDeclarations):
            return "input"
        if isinstance(declarations, tf.OutputDeclarations):
            return "output"
        if isinstance(declarations, tf.VariableDeclarations):
            attribute = str(declarations.attrs or "").upper()
            if attribute in ("", "NONE"):
                return "var"
            if attribute == "CONSTANT":
                return "constant"
        raise AssertionError(f"unsupported declarations {declarations!r}")

    def _declare(self, item: Any, section: str) -> None:
        names = [_name(declared.variable.name) for declared in item.variables]
        init = item.init
        if isinstance(item, tf.VariableOneInitDeclaration):
            kind = _KINDS[str(init.spec.type).upper()]
            shape: tuple[tuple[int, int], ...] = ()
            elements = [] if init.value is None else [init.value]
        elif isinstance(item, tf.ArrayVariableInitDeclaration):
            kind = _KINDS[str(init.spec.type.type_name).upper()]
            shape = tuple(
                (_integer(sub.start, self.variables), _integer(sub.stop, self.variables))
                for sub in init.spec.subranges
            )
            elements = [] if init.value is None else _flatten(init.value)
        else:
            raise AssertionError(f"unsupported declaration {item!r}")
        for name in names:
            if name in self.variables:
                raise AssertionError(f"{name} is declared twice (identifiers ignore case)")
            variable = _Variable(kind, section, shape)
            if section == "constant":
                if len(elements) != max(variable.size, 1):
                    raise AssertionError(
                        f"{name}: {len(elements)} initial values for {variable.size} elements"
                    )
                values = [self._literal(element, kind) for element in elements]
                variable.value = values if shape else values[0]
            elif elements:
                raise AssertionError(f"{name}: only constants are initialised here")
            self.variables[name] = variable

    def _literal(self, node: Any, kind: str) -> Any:
        code, found = self._expression(node)
        if found != kind:
            raise AssertionError(f"a {found} literal initialises an {kind}")
        return eval(code, {"s": {}, "_at": _at})

    # -- expressions ---------------------------------------------------------------------

    def _variable(self, node: Any) -> tuple[str, str, str]:
        """``(python, kind, name)`` of a variable reference."""
        if isinstance(node, tf.SimpleVariable):
            name = _name(node.name)
            variable = self._known(name)
            if variable.shape:
                raise AssertionError(f"{name} is an array: it needs its subscripts")
            return f"s[{name!r}]", variable.kind, name
        if isinstance(node, tf.MultiElementVariable) and len(node.elements) == 1:
            name = _name(node.name.name)
            variable = self._known(name)
            subscripts = node.elements[0]
            if not isinstance(subscripts, tf.SubscriptList) or not variable.shape:
                raise AssertionError(f"unsupported element access {node!r}")
            if len(subscripts.subscripts) != len(variable.shape):
                raise AssertionError(f"{name} has {len(variable.shape)} dimensions")
            flat, stride = [], 1
            for subscript, (low, high) in reversed(
                list(zip(subscripts.subscripts, variable.shape, strict=True))
            ):
                code, kind = self._expression(subscript)
                if kind != "INT":
                    raise AssertionError(f"a subscript of {name} is {kind}, not INT")
                flat.append(f"_at({code}, {low}, {high}) * {stride}")
                stride *= high - low + 1
            return f"s[{name!r}][{' + '.join(flat)}]", variable.kind, name
        raise AssertionError(f"unsupported variable {node!r}")

    def _known(self, name: str) -> _Variable:
        if name not in self.variables:
            raise AssertionError(f"{name} is not declared")
        return self.variables[name]

    def _expression(self, node: Any) -> tuple[str, str]:
        """``(python, kind)`` of an expression."""
        if isinstance(node, tf.Real) and node.type_name is None:
            return repr(float(str(node.value))), "LREAL"
        if isinstance(node, tf.Integer) and node.type_name is None:
            return repr(int(str(node.value))), "INT"
        if isinstance(node, tf.Boolean):
            return repr(str(node.value).upper() == "TRUE"), "BOOL"
        if isinstance(node, (tf.SimpleVariable, tf.MultiElementVariable)):
            code, kind, _ = self._variable(node)
            return code, kind
        if isinstance(node, tf.FunctionCall):
            name = str(node.name).upper()
            arguments = node.parameters
            if name != "SQRT" or len(arguments) != 1 or arguments[0].name is not None:
                raise AssertionError(f"unsupported call {node!r}: only SQRT(x) of the standard")
            code, kind = self._expression(arguments[0].value)
            if kind != "LREAL":
                raise AssertionError(f"SQRT of {kind}: it takes an LREAL")
            return f"_sqrt({code})", "LREAL"
        if isinstance(node, tf.ParenthesizedExpression):
            code, kind = self._expression(node.expr)
            return f"({code})", kind
        if isinstance(node, tf.UnaryOperation):
            code, kind = self._expression(node.expr)
            op = str(node.op).upper()
            if op == "NOT" and kind == "BOOL":
                return f"(not {code})", "BOOL"
            if op in ("-", "+") and kind in ("LREAL", "INT"):
                return f"({op}{code})", kind
            raise AssertionError(f"{op} on {kind}")
        if isinstance(node, tf.BinaryOperation):
            left, left_kind = self._expression(node.left)
            right, right_kind = self._expression(node.right)
            op = str(node.op).upper()
            if left_kind != right_kind:
                raise AssertionError(f"{left_kind} {op} {right_kind} mixes types")
            if op in _ARITHMETIC and left_kind in ("LREAL", "INT"):
                if op == "/" and left_kind == "INT":
                    return f"_divide({left}, {right})", "INT"
                return f"({left} {op} {right})", left_kind
            if op in _COMPARISON and left_kind in ("LREAL", "INT"):
                return f"({left} {_COMPARISON[op]} {right})", "BOOL"
            if op in ("=", "<>") and left_kind == "BOOL":
                return f"({left} {_COMPARISON[op]} {right})", "BOOL"
            if op in _LOGIC and left_kind == "BOOL":
                return f"({left} {_LOGIC[op]} {right})", "BOOL"
            raise AssertionError(f"{left_kind} {op} {right_kind}")
        raise AssertionError(f"unsupported expression {node!r}")

    # -- statements ----------------------------------------------------------------------

    def _statements(
        self, node: Any, depth: int, lines: list[str], controls: frozenset[str]
    ) -> None:
        statements = node.statements if isinstance(node, tf.StatementList) else node
        pad = "    " * depth
        if not statements:
            lines.append(pad + "pass")
        for statement in statements:
            self._statement(statement, depth, lines, controls)

    def _statement(self, node: Any, depth: int, lines: list[str], controls: frozenset[str]) -> None:
        pad = "    " * depth
        if isinstance(node, tf.AssignmentStatement):
            value, kind = self._expression(node.expression)
            for target in node.variables:
                code, target_kind, name = self._variable(target)
                section = self.variables[name].section
                if section in ("constant", "input"):
                    raise AssertionError(f"{name} is {section}: it cannot be assigned")
                if name in controls:
                    raise AssertionError(f"{name} controls a loop: the loop may not assign it")
                if target_kind != kind:
                    raise AssertionError(f"{name} ({target_kind}) := {kind}")
                lines.append(f"{pad}{code} = {value}")
        elif isinstance(node, tf.IfStatement):
            branches = [(node.if_expression, node.statements)]
            branches += [(clause.if_expression, clause.statements) for clause in node.else_ifs]
            for index, (condition, body) in enumerate(branches):
                code, kind = self._expression(condition)
                if kind != "BOOL":
                    raise AssertionError(f"an IF condition is {kind}")
                lines.append(f"{pad}{'if' if index == 0 else 'elif'} {code}:")
                self._statements(body, depth + 1, lines, controls)
            if node.else_clause is not None:
                lines.append(f"{pad}else:")
                self._statements(node.else_clause.statements, depth + 1, lines, controls)
        elif isinstance(node, tf.ForStatement):
            control, kind, name = self._variable(node.control)
            if kind != "INT" or self.variables[name].shape:
                raise AssertionError(f"the loop variable {name} is not an INT")
            start, start_kind = self._expression(node.from_)
            stop, stop_kind = self._expression(node.to)
            step = 1 if node.step is None else _integer(node.step)
            if (start_kind, stop_kind) != ("INT", "INT") or step == 0:
                raise AssertionError(f"the loop over {name} needs INT bounds and a step")
            # the bounds are evaluated once, as they are on entering an IEC FOR loop
            counter = f"_k{next(self._loops)}"
            end = f"({stop}) + 1" if step > 0 else f"({stop}) - 1"
            lines.append(f"{pad}for {counter} in range({start}, {end}, {step}):")
            lines.append(f"{pad}    {control} = {counter}")
            self._statements(node.statements, depth + 1, lines, controls | {name})
            # after the loop its control variable's value is implementation-dependent (IEC
            # 61131-3, 3.3.2.4): a read before the next assignment fails here
            lines.append(f"{pad}{control} = None")
        elif isinstance(node, tf.ReturnStatement):
            lines.append(f"{pad}return")
        else:
            raise AssertionError(f"unsupported statement {type(node).__name__}")

    # -- calls ---------------------------------------------------------------------------

    def __call__(self, **inputs: Any) -> dict[str, Any]:
        """One call of the block: set its inputs, run its body, read its outputs."""
        for name, value in inputs.items():
            variable = self._known(name.lower())
            if variable.section != "input":
                raise AssertionError(f"{name} is not an input")
            expected = {"LREAL": float, "INT": int, "BOOL": bool}[variable.kind]
            if type(value) is not expected:
                raise AssertionError(f"{name} takes {variable.kind}, not {type(value).__name__}")
            self.memory[name.lower()] = value
        self._body(self.memory, _at)
        return {
            name: self.memory[name]
            for name, variable in self.variables.items()
            if variable.section == "output"
        }


def _at(index: int, low: int, high: int) -> int:
    if not low <= index <= high:
        raise IndexError(f"subscript {index} outside [{low}, {high}]")
    return index - low


def _sqrt(value: float) -> float:
    """IEC 61131-3's SQRT on an IEEE-754 machine: correctly rounded, NaN below zero."""
    return math.sqrt(value) if value >= 0.0 else math.nan


def _divide(left: int, right: int) -> int:
    quotient = abs(left) // abs(right)
    return quotient if (left >= 0) == (right > 0) else -quotient
