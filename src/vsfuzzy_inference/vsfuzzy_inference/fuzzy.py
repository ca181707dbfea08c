"""
The fuzzy engine of the paper (§2): sets, rules and inference as data plus small functions.

Inference, exactly as the paper states it:

* inputs are fuzzy singletons (crisp values already scaled to [-1, 1]);
* AND is min, implication is Larsen's product  mu(x, y) = mu_A(x) * mu_B(y);
* composition is sup-min:  mu_B'(y) = sup_x min(mu_A'(x), mu_A(x) mu_B(y)).  With a singleton input
  at x0 the sup is taken at x0 alone, so each rule yields its consequent scaled by its firing
  strength alpha = min_i mu_Ai(x0_i);
* defuzzification is the centre average  U = sum(alpha_r c_r) / sum(alpha_r), c_r the centre of the
  rule's consequent set (a scaled symmetric triangle keeps its centre, so Larsen's product and the
  centre average agree).

No-fire policy (the paper is silent): with three inputs no rule fires exactly when |SE| = 1 and E
or DE lies outside ZO (the SE rules need E = DE = ZO and "SE is Z" has zero membership).  Then the
output is that of the two-input rule base at (E, DE) — the same as the three-input base at SE = 0 —
and the result says so (``fallback=True``).  A rule base whose inputs do not cover [-1, 1] could
leave even the two-input base silent; :func:`load_rule_base` rejects such partitions, so the policy
always yields a finite number.
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from vsfuzzy_params import read_data_file

__all__ = [
    'reshape_knowledge',
    'FuzzyKnowledge',
    'FuzzySet',
    'Inference',
    'RuleBase',
    'RuleBaseError',
    'Rule',
    'Variable',
    'load_rule_base',
    'rule_bases_from_dict',
    'PAPER_RULES',
]

PAPER_RULES = 'paper_rules.yaml'
MAX_RULE_FILE_BYTES = 256 << 10  # a rule base is a few KiB; refused larger, before parsing


class RuleBaseError(ValueError):
    """The rule-base file is inconsistent: unknown label, missing cell, duplicate rule, ..."""


@dataclass(frozen=True)
class FuzzySet:
    """
    A triangular fuzzy set; a shoulder stays at membership 1 beyond its centre.

    ``half_width`` on both sides, or on the left only when ``right_half_width`` is given (an
    asymmetric triangle, as a reshaped partition needs).
    """

    label: str
    centre: float
    half_width: float
    left_shoulder: bool = False
    right_shoulder: bool = False
    right_half_width: float | None = None

    def membership(self, x: float) -> float:
        if self.left_shoulder and x <= self.centre:
            return 1.0
        if self.right_shoulder and x >= self.centre:
            return 1.0
        w = (
            self.half_width
            if self.right_half_width is None or x < self.centre
            else self.right_half_width
        )
        mu = 1.0 - abs(x - self.centre) / w
        return mu if mu > 0.0 else 0.0

    def membership_array(self, x: np.ndarray) -> np.ndarray:
        w = (
            self.half_width
            if self.right_half_width is None
            else np.where(x < self.centre, self.half_width, self.right_half_width)
        )
        mu = np.maximum(0.0, 1.0 - np.abs(x - self.centre) / w)
        if self.left_shoulder:
            mu = np.where(x <= self.centre, 1.0, mu)
        if self.right_shoulder:
            mu = np.where(x >= self.centre, 1.0, mu)
        return mu


@dataclass(frozen=True)
class Variable:
    """A linguistic variable: named sets ordered by centre, the outer two being shoulders."""

    name: str
    sets: tuple[FuzzySet, ...]

    def index(self, label: str) -> int:
        for i, s in enumerate(self.sets):
            if s.label == label:
                return i
        raise RuleBaseError(
            f"unknown label '{label}' for variable {self.name} "
            f'(known: {", ".join(s.label for s in self.sets)})'
        )

    def active(self, x: float) -> list[tuple[int, float]]:
        """(set index, membership) of every set with membership > 0 at x."""
        out = []
        for i, s in enumerate(self.sets):
            mu = s.membership(x)
            if mu > 0.0:
                out.append((i, mu))
        return out


@dataclass(frozen=True)
class Rule:
    """IF input_0 is antecedent[0] AND ... THEN output is consequent (indices into the sets)."""

    antecedent: tuple[int, ...]
    consequent: int


@dataclass(frozen=True)
class Inference:
    """The result of one inference: U, whether any rule fired, and the fallback flag."""

    output: float
    total_strength: float
    fallback: bool = False


@dataclass(frozen=True)
class RuleBase:
    """Inputs, output and rules; every rule names one set of every input."""

    inputs: tuple[Variable, ...]
    output: Variable
    rules: tuple[Rule, ...]

    def __post_init__(self) -> None:
        # Precompute the lookup used by the scalar inference: antecedent -> consequent centre.
        table = {r.antecedent: self.output.sets[r.consequent].centre for r in self.rules}
        object.__setattr__(self, '_centres', table)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.inputs)

    def infer_raw(self, values: Sequence[float]) -> tuple[float, float]:
        """
        (sum alpha*c, sum alpha) over the rules.

        Only sets with nonzero membership are visited.
        """
        centres = self._centres
        num = 0.0
        den = 0.0
        actives = [var.active(x) for var, x in zip(self.inputs, values)]
        for combo in itertools.product(*actives):
            c = centres.get(tuple(i for i, _ in combo))
            if c is None:
                continue
            alpha = min(mu for _, mu in combo)
            num += alpha * c
            den += alpha
        return num, den

    def infer(self, values: Sequence[float]) -> Inference:
        """Centre-average output; ``output`` is NaN-free only if ``total_strength`` > 0."""
        if len(values) != len(self.inputs):
            raise ValueError(
                f'expected {len(self.inputs)} inputs {self.input_names}, got {len(values)}'
            )
        num, den = self.infer_raw(values)
        return Inference(num / den if den > 0.0 else float('nan'), den)

    def infer_array(self, *values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Vectorised inference.

        (U, total strength) for arrays of inputs (U is NaN where none fire).
        """
        values = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in values])
        memberships = [
            [s.membership_array(x) for s in var.sets] for var, x in zip(self.inputs, values)
        ]
        num = np.zeros(values[0].shape)
        den = np.zeros(values[0].shape)
        for rule in self.rules:
            alpha = memberships[0][rule.antecedent[0]]
            for k in range(1, len(rule.antecedent)):
                alpha = np.minimum(alpha, memberships[k][rule.antecedent[k]])
            num += alpha * self.output.sets[rule.consequent].centre
            den += alpha
        with np.errstate(invalid='ignore', divide='ignore'):
            return num / den, den


@dataclass(frozen=True)
class FuzzyKnowledge:
    """The paper's pair of rule bases: two inputs (E, DE) and three inputs (E, DE, SE)."""

    two_input: RuleBase
    three_input: RuleBase

    def pd(self, e: float, de: float) -> float:
        """U of the two-input base (always fires: the E and DE partitions cover [-1, 1])."""
        num, den = self.two_input.infer_raw((e, de))
        return num / den

    def pid(self, e: float, de: float, se: float) -> Inference:
        """U of the three-input base, with the no-fire policy of the module docstring."""
        num, den = self.three_input.infer_raw((e, de, se))
        if den > 0.0:
            return Inference(num / den, den)
        return Inference(self.pd(e, de), 0.0, fallback=True)

    def pid_array(self, e, de, se) -> np.ndarray:
        """Vectorised :meth:`pid` (fallback included)."""
        u3, den = self.three_input.infer_array(e, de, se)
        u2, _ = self.two_input.infer_array(e, de)
        return np.where(den > 0.0, u3, u2)


# ---- loading and validation
# ----------------------------------------------------------------------

FIVE = ('NL', 'NS', 'ZO', 'PS', 'PL')


def _reshaped(var: Variable, b: float) -> Variable:
    """
    Return the five-set partition with its inner centres at +-b.

    (0 < b < 1), still a partition: each triangle reaches 0 at its neighbours' centres (asymmetric
    where the spacing is).
    """
    if tuple(s.label for s in var.sets) != FIVE:
        raise ValueError(
            f'reshaping needs the five sets {FIVE} of the paper, {var.name} has '
            f'{tuple(s.label for s in var.sets)}'
        )
    if not 0.0 < b < 1.0:
        raise ValueError(f'an inner breakpoint must be in (0, 1), got {b}')
    return Variable(
        var.name,
        (
            FuzzySet('NL', -1.0, 1.0 - b, left_shoulder=True),
            FuzzySet('NS', -b, 1.0 - b, right_half_width=b),
            FuzzySet('ZO', 0.0, b),
            FuzzySet('PS', b, b, right_half_width=1.0 - b),
            FuzzySet('PL', 1.0, 1.0 - b, right_shoulder=True),
        ),
    )


def reshape_knowledge(
    knowledge: FuzzyKnowledge, *, output: float = 0.5, error: float = 0.5, error_rate: float = 0.5
) -> FuzzyKnowledge:
    """
    Return the rule bases with reshaped sets, as MATLAB's ``tunefis`` tunes a surface.

    The output singletons NS / PS at -+``output`` (odd-symmetric and monotone: NL -1 < NS < ZO 0 <
    PS < PL 1) and the inner breakpoints of E and DE at +-``error`` / +-``error_rate``.  The
    paper's values (0.5 each) return ``knowledge`` itself, so its tables stay bit for bit.
    """
    if output == 0.5 and error == 0.5 and error_rate == 0.5:
        return knowledge
    two, three = knowledge.two_input, knowledge.three_input
    e, de = _reshaped(two.inputs[0], error), _reshaped(two.inputs[1], error_rate)
    if tuple(s.label for s in two.output.sets) != FIVE or not 0.0 < output < 1.0:
        raise ValueError(f'the output needs the five sets {FIVE} and 0 < output < 1, got {output}')
    u = Variable(
        two.output.name,
        tuple(
            FuzzySet(st.label, c, st.half_width, st.left_shoulder, st.right_shoulder)
            for st, c in zip(two.output.sets, (-1.0, -output, 0.0, output, 1.0))
        ),
    )
    return FuzzyKnowledge(
        two_input=RuleBase((e, de), u, two.rules),
        three_input=RuleBase((e, de, three.inputs[2]), u, three.rules),
    )


def _variable(name: str, raw: Any) -> Variable:
    if not isinstance(raw, Mapping) or not raw:
        raise RuleBaseError(f'variable {name}: expected a mapping label -> [centre, half_width]')
    items = []
    for label, spec in raw.items():
        if (
            not isinstance(spec, (list, tuple))
            or len(spec) != 2
            or not all(isinstance(v, (int, float)) for v in spec)
            or not spec[1] > 0
        ):
            raise RuleBaseError(
                f'variable {name}, set {label}: expected [centre, half_width > 0], got {spec!r}'
            )
        items.append((float(spec[0]), str(label), float(spec[1])))
    items.sort()
    if len({c for c, _, _ in items}) != len(items):
        raise RuleBaseError(f'variable {name}: two sets share a centre')
    sets = tuple(
        FuzzySet(label, c, w, left_shoulder=(i == 0), right_shoulder=(i == len(items) - 1))
        for i, (c, label, w) in enumerate(items)
    )
    # A partition must leave no gap inside [-1, 1], or a two-input inference could fire nothing.
    for a, b in zip(sets, sets[1:]):
        if not a.centre + a.half_width > b.centre - b.half_width:
            raise RuleBaseError(f'variable {name}: sets {a.label} and {b.label} leave a gap')
    if sets[0].centre > -1.0 or sets[-1].centre < 1.0:
        raise RuleBaseError(f'variable {name}: the outer sets must reach -1 and 1 (shoulders)')
    return Variable(name, sets)


def _check_labels(var: Variable, label: Any, where: str) -> int:
    if not isinstance(label, str):
        raise RuleBaseError(f'{where}: label must be a string, got {label!r}')
    try:
        return var.index(label)
    except RuleBaseError as exc:
        raise RuleBaseError(f'{where}: {exc}') from None


def rule_bases_from_dict(data: Mapping[str, Any]) -> FuzzyKnowledge:
    """
    Build the two- and three-input rule bases from the parsed YAML.

    (see ``data/paper_rules.yaml``).
    """
    if not isinstance(data, Mapping):
        raise RuleBaseError('the rule file must hold a mapping')
    for key in ('variables', 'output', 'table'):
        if key not in data:
            raise RuleBaseError(f"missing key '{key}'")
    variables = {str(n): _variable(str(n), raw) for n, raw in data['variables'].items()}
    out_name = data['output']
    if out_name not in variables:
        raise RuleBaseError(f"output variable '{out_name}' is not defined under 'variables'")
    output = variables[out_name]
    table = data['table']
    for key in ('row', 'column', 'columns', 'rows', 'steady_state'):
        if key not in table:
            raise RuleBaseError(f"missing key 'table.{key}'")
    row_var, col_var = variables.get(table['row']), variables.get(table['column'])
    if row_var is None or col_var is None:
        raise RuleBaseError(
            f'table.row/column name unknown variables ({table["row"]}, {table["column"]})'
        )
    ss = table['steady_state']
    ss_var = variables.get(ss.get('variable'))
    if ss_var is None:
        raise RuleBaseError(f"table.steady_state.variable '{ss.get('variable')}' is not defined")
    ss_label = _check_labels(ss_var, ss.get('label'), 'table.steady_state')

    columns = [_check_labels(col_var, c, 'table.columns') for c in table['columns']]
    if sorted(columns) != list(range(len(col_var.sets))):
        raise RuleBaseError(f'table.columns must list every set of {col_var.name} once')
    rows_raw = table['rows']
    missing = [s.label for s in row_var.sets if s.label not in rows_raw]
    if missing:
        raise RuleBaseError(f'table.rows: missing row(s) {", ".join(missing)} of {row_var.name}')
    two, three = [], []
    for row_label, cells in rows_raw.items():
        r = _check_labels(row_var, row_label, 'table.rows')
        if not isinstance(cells, list) or len(cells) != len(columns):
            raise RuleBaseError(
                f'table.rows.{row_label}: expected {len(columns)} cells, got '
                f'{len(cells) if isinstance(cells, list) else cells!r}'
            )
        for c, cell in zip(columns, cells):
            u = _check_labels(output, cell, f'table.rows.{row_label}')
            two.append(Rule((r, c), u))
            three.append(Rule((r, c, ss_label), u))
    order = (row_var.name, col_var.name, ss_var.name)
    for i, raw in enumerate(data.get('rules') or []):
        where = f'rules[{i}]'
        if not isinstance(raw, Mapping) or 'if' not in raw or 'then' not in raw:
            raise RuleBaseError(f'{where}: expected {{if: {{...}}, then: LABEL}}')
        cond = raw['if']
        if set(cond) != set(order):
            raise RuleBaseError(f'{where}: the condition must name exactly {", ".join(order)}')
        antecedent = tuple(_check_labels(variables[n], cond[n], f'{where}.if.{n}') for n in order)
        three.append(Rule(antecedent, _check_labels(output, raw['then'], f'{where}.then')))
    seen: dict[tuple[int, ...], int] = {}
    for k, rule in enumerate(three):
        if rule.antecedent in seen:
            labels = ', '.join(
                f'{order[j]} is {(row_var, col_var, ss_var)[j].sets[i].label}'
                for j, i in enumerate(rule.antecedent)
            )
            raise RuleBaseError(f'duplicate rule: IF {labels} is stated twice')
        seen[rule.antecedent] = k
    return FuzzyKnowledge(
        two_input=RuleBase((row_var, col_var), output, tuple(two)),
        three_input=RuleBase((row_var, col_var, ss_var), output, tuple(three)),
    )


def load_rule_base(path: str | Path | None = None) -> FuzzyKnowledge:
    """Load a rule file: the paper's (packaged) by default."""
    data, origin = read_data_file(
        None if path is None or str(path) == '' else path,
        package='vsfuzzy_inference',
        name=PAPER_RULES,
        limit=MAX_RULE_FILE_BYTES,
        error=RuleBaseError,
        what='rule file',
    )
    try:
        return rule_bases_from_dict(data)
    except RuleBaseError as exc:
        raise RuleBaseError(f'{origin}: {exc}') from exc
