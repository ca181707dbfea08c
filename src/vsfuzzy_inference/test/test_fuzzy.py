"""The fuzzy engine and the look-up tables against the paper and against hand computation."""

import copy
from importlib import resources
import itertools

import numpy as np
import pytest
from vsfuzzy_inference.fuzzy import FuzzySet, load_rule_base, rule_bases_from_dict, RuleBaseError
from vsfuzzy_inference.lut import build_tables, Grid
import yaml


@pytest.fixture(scope='module')
def kb():
    return load_rule_base()


@pytest.fixture(scope='module')
def tables(kb):
    return build_tables(kb)


@pytest.fixture()
def raw():
    text = resources.files('vsfuzzy_inference').joinpath('data', 'paper_rules.yaml').read_text()
    return yaml.safe_load(text)


def test_sets_and_shoulders():
    zo = FuzzySet('ZO', 0.0, 0.5)
    assert zo.membership(0.3) == pytest.approx(0.4)
    assert zo.membership(0.5) == 0.0 and zo.membership(-0.7) == 0.0
    pl = FuzzySet('PL', 1.0, 0.5, right_shoulder=True)
    assert pl.membership(0.75) == pytest.approx(0.5) and pl.membership(5.0) == 1.0
    nl = FuzzySet('NL', -1.0, 0.5, left_shoulder=True)
    assert nl.membership(-3.0) == 1.0 and nl.membership(-0.5) == 0.0


def test_rule_count(kb):
    assert len(kb.two_input.rules) == 25
    assert len(kb.three_input.rules) == 27


def test_paper_fig3_worked_example(kb):
    """E' = 0.3, DE' = -0.25, SE' = -0.25 with the paper's rules R1 and R2 (Fig. 3), by hand."""
    E, DE, SE = 0.3, -0.25, -0.25
    var = {v.name: v for v in kb.three_input.inputs}
    mu = lambda name, label, x: var[name].sets[var[name].index(label)].membership(x)  # noqa: E731
    # R1: E is ZO and DE is ZO and SE is N -> U is NS
    a1 = min(mu('E', 'ZO', E), mu('DE', 'ZO', DE), mu('SE', 'N', SE))
    # R2: E is PS and DE is NS and SE is Z -> U is ZO
    a2 = min(mu('E', 'PS', E), mu('DE', 'NS', DE), mu('SE', 'Z', SE))
    assert (mu('E', 'ZO', E), mu('DE', 'ZO', DE), mu('SE', 'N', SE)) == pytest.approx(
        (0.4, 0.5, 0.25)
    )
    assert (mu('E', 'PS', E), mu('DE', 'NS', DE), mu('SE', 'Z', SE)) == pytest.approx(
        (0.6, 0.5, 0.75)
    )
    assert (a1, a2) == pytest.approx((0.25, 0.5))
    # Centre average of the two: (0.25 * -0.5 + 0.5 * 0) / 0.75
    two_rules = (a1 * -0.5 + a2 * 0.0) / (a1 + a2)
    assert two_rules == pytest.approx(-1.0 / 6.0)
    # The whole rule base at the same point: every rule whose sets are active, by hand:
    # (ZO,NS,Z)->NS 0.4, (ZO,ZO,Z)->ZO 0.4, (PS,NS,Z)->ZO 0.5, (PS,ZO,Z)->PS 0.5, (ZO,ZO,N)->NS
    # 0.25
    num = 0.4 * -0.5 + 0.4 * 0 + 0.5 * 0 + 0.5 * 0.5 + 0.25 * -0.5
    den = 0.4 + 0.4 + 0.5 + 0.5 + 0.25
    res = kb.pid(E, DE, SE)
    assert not res.fallback
    assert res.total_strength == pytest.approx(den)
    assert res.output == pytest.approx(num / den)


def test_pd_surface_near_origin_is_proportional(kb):
    # With DE = 0 and |E| < 0.5 only ZO and PS/NS of E fire: U = E exactly.
    for e in np.linspace(-0.49, 0.49, 21):
        assert kb.pd(float(e), 0.0) == pytest.approx(float(e), abs=1e-15)


def test_three_inputs_at_se_zero_equal_two_inputs(kb):
    rng = np.random.default_rng(5)
    for e, de in rng.uniform(-1.2, 1.2, (500, 2)):
        assert kb.pid(e, de, 0.0).output == pytest.approx(kb.pd(e, de), abs=1e-15)


def test_no_rule_fires_policy(kb):
    # |SE| = 1 kills "SE is Z"; E outside ZO kills the SE rules: the 2-input output is used.
    res = kb.pid(0.7, 0.0, 1.0)
    assert res.fallback and res.total_strength == 0.0
    assert res.output == pytest.approx(kb.pd(0.7, 0.0))
    res = kb.pid(0.0, -0.6, -1.0)
    assert res.fallback and np.isfinite(res.output)
    # Inside ZO the SE rule alone fires: U is its consequent's centre.
    res = kb.pid(0.2, 0.1, 1.0)
    assert not res.fallback and res.output == pytest.approx(0.5)


def test_vectorised_inference_equals_scalar(kb):
    rng = np.random.default_rng(6)
    pts = rng.uniform(-1.0, 1.0, (2000, 3))
    u = kb.pid_array(pts[:, 0], pts[:, 1], pts[:, 2])
    for k in range(0, 2000, 37):
        assert u[k] == pytest.approx(kb.pid(*pts[k]).output, abs=1e-14)


def test_odd_symmetry(kb, tables):
    rng = np.random.default_rng(7)
    for e, de, se in rng.uniform(-1.0, 1.0, (1000, 3)):
        assert kb.pid(-e, -de, -se).output == pytest.approx(-kb.pid(e, de, se).output, abs=1e-14)
        assert kb.pd(-e, -de) == pytest.approx(-kb.pd(e, de), abs=1e-14)
        assert tables.pd(-e, -de) == pytest.approx(-tables.pd(e, de), abs=1e-12)
        assert tables.pid(-e, -de, -se)[0] == pytest.approx(-tables.pid(e, de, se)[0], abs=1e-12)


def test_table_shapes_and_memory(tables):
    assert tables.pd_table.array.shape == (21, 21)
    assert tables.pid_table.array.shape == (11, 11, 21)
    mem = tables.memory()
    assert (mem.entries_2d, mem.entries_3d, mem.entries_full) == (441, 2541, 9261)
    assert mem.saving == pytest.approx(1 - 2982 / 9261)
    assert mem.size_bytes() == 2982 * 8


def test_tables_equal_direct_inference_at_every_grid_point(kb, tables):
    g = tables.pd_table.gx.points()
    for e, de in itertools.product(g, g):
        assert tables.pd(e, de) == pytest.approx(kb.pd(e, de), abs=1e-12)
    g3, gs = tables.pid_table.gx.points(), tables.pid_table.gz.points()
    for e, de, se in itertools.product(g3, g3, gs):
        assert tables.pid(e, de, se)[0] == pytest.approx(kb.pid(e, de, se).output, abs=1e-12)


def test_trilinear_is_exact_on_a_linear_function(kb):
    from vsfuzzy_inference.lut import Table3D

    g = Grid.over(-0.5, 0.5, 0.1)
    gz = Grid.over(-1.0, 1.0, 0.1)
    x, y, z = np.meshgrid(g.points(), g.points(), gz.points(), indexing='ij')
    t = Table3D(g, g, gz, 2 * x - 3 * y + 0.5 * z + 0.1 * x * y * z)
    rng = np.random.default_rng(8)
    for a, b, c in zip(
        rng.uniform(-0.5, 0.5, 200), rng.uniform(-0.5, 0.5, 200), rng.uniform(-1, 1, 200)
    ):
        assert t(a, b, c) == pytest.approx(2 * a - 3 * b + 0.5 * c + 0.1 * a * b * c, abs=1e-12)


def test_outside_3d_domain_uses_direct_inference(kb, tables):
    u, fallback = tables.pid(0.8, 0.1, 0.3)
    assert u == pytest.approx(kb.pid(0.8, 0.1, 0.3).output) and not fallback
    u, fallback = tables.pid(0.8, 0.1, 1.0)
    assert fallback and u == pytest.approx(kb.pd(0.8, 0.1))


def test_finer_tables_are_more_accurate(kb, tables):
    fine = build_tables(kb, 0.02)
    rng = np.random.default_rng(9)
    pts = rng.uniform(-0.5, 0.5, (3000, 3))
    pts[:, 2] *= 2
    exact = kb.pid_array(pts[:, 0], pts[:, 1], pts[:, 2])
    err = lambda t: np.abs([t.pid(*p)[0] for p in pts] - exact)  # noqa: E731
    coarse, finer = err(tables), err(fine)
    assert np.sqrt(np.mean(finer**2)) < 0.5 * np.sqrt(np.mean(coarse**2))
    assert coarse.max() > 0.05  # the steep bands the paper's 0.1 grid cannot follow


# ---- rule file validation
# -------------------------------------------------------------------------


def test_make_surface_gives_the_tables_asked_for_or_direct_inference(kb):
    from vsfuzzy_inference.lut import DirectSurface, make_surface

    paper, fine = make_surface(kb, 'paper'), make_surface(kb, 'fine', 0.05)
    assert paper.pd_table.gx.step == pytest.approx(0.1) and paper.memory().entries == 441 + 2541
    assert fine.pd_table.gx.step == pytest.approx(0.05)
    direct = make_surface(kb, 'direct')
    assert isinstance(direct, DirectSurface)
    assert direct.pd(0.23, -0.41) == kb.pd(0.23, -0.41)
    assert direct.pid(0.8, 0.1, 1.0) == (pytest.approx(kb.pd(0.8, 0.1)), True)
    with pytest.raises(ValueError, match="surface must be one of paper, fine, direct, got 'lut'"):
        make_surface(kb, 'lut')


def test_unknown_label(raw):
    raw['table']['rows']['PS'][2] = 'HUGE'
    with pytest.raises(RuleBaseError, match="table.rows.PS: unknown label 'HUGE'"):
        rule_bases_from_dict(raw)


def test_missing_cell_and_row(raw):
    bad = copy.deepcopy(raw)
    bad['table']['rows']['ZO'] = bad['table']['rows']['ZO'][:4]
    with pytest.raises(RuleBaseError, match='table.rows.ZO: expected 5 cells, got 4'):
        rule_bases_from_dict(bad)
    del raw['table']['rows']['NL']
    with pytest.raises(RuleBaseError, match='missing row.*NL'):
        rule_bases_from_dict(raw)


def test_duplicate_rule(raw):
    raw['rules'].append({'if': {'E': 'ZO', 'DE': 'ZO', 'SE': 'P'}, 'then': 'PL'})
    with pytest.raises(RuleBaseError, match='duplicate rule: IF E is ZO, DE is ZO, SE is P'):
        rule_bases_from_dict(raw)
    raw['rules'] = [{'if': {'E': 'ZO', 'DE': 'ZO', 'SE': 'Z'}, 'then': 'PS'}]
    with pytest.raises(RuleBaseError, match='duplicate rule'):
        rule_bases_from_dict(raw)


def test_rule_naming_wrong_variables(raw):
    raw['rules'][0]['if'] = {'E': 'ZO', 'SE': 'P'}
    with pytest.raises(
        RuleBaseError, match=r'rules\[0\]: the condition must name exactly E, DE, SE'
    ):
        rule_bases_from_dict(raw)


def test_partition_with_gap(raw):
    raw['variables']['E']['NS'] = [-0.5, 0.2]
    raw['variables']['E']['ZO'] = [0.0, 0.2]
    with pytest.raises(RuleBaseError, match='leave a gap'):
        rule_bases_from_dict(raw)


def test_missing_rule_file(tmp_path):
    with pytest.raises(RuleBaseError, match='rule file: cannot read'):
        load_rule_base(tmp_path / 'none.yaml')


# ---- reshaped surfaces (the tuner's --tune-surface)
# -------------------------------------------------


def test_reshaping_to_the_papers_values_is_the_same_knowledge():
    from vsfuzzy_inference.fuzzy import reshape_knowledge

    kb = load_rule_base()
    assert reshape_knowledge(kb) is kb


def test_a_reshaped_surface_stays_a_partition_odd_symmetric_and_monotone():
    import numpy as np
    from vsfuzzy_inference.fuzzy import reshape_knowledge
    from vsfuzzy_inference.lut import build_tables

    kb = reshape_knowledge(load_rule_base(), output=0.3, error=0.2, error_rate=0.7)
    e_var = kb.two_input.inputs[0]
    xs = np.linspace(-1, 1, 2001)
    total = sum(s.membership_array(xs) for s in e_var.sets)
    assert np.allclose(total, 1.0)  # a partition everywhere
    assert [s.centre for s in kb.two_input.output.sets] == [-1.0, -0.3, 0.0, 0.3, 1.0]
    assert [s.centre for s in e_var.sets] == [-1.0, -0.2, 0.0, 0.2, 1.0]
    for e, de in ((0.1, 0.05), (0.3, -0.6), (0.9, 0.2)):
        assert kb.pd(-e, -de) == pytest.approx(-kb.pd(e, de), abs=1e-12)  # odd symmetry
    u = [kb.pd(e, 0.0) for e in np.linspace(-1, 1, 201)]
    assert all(b >= a - 1e-12 for a, b in zip(u, u[1:]))  # monotone in E
    tables = build_tables(kb, 0.1)  # rebuilt tables
    for e in np.linspace(-1, 1, 21):
        for de in np.linspace(-1, 1, 21):
            assert tables.pd(e, de) == pytest.approx(kb.pd(e, de), abs=1e-12)


def test_a_rule_file_that_is_not_a_regular_file_is_refused_before_it_is_read(tmp_path):
    import os

    fifo = tmp_path / 'rules.fifo'
    os.mkfifo(fifo)  # opened and read, it would block for ever
    with pytest.raises(RuleBaseError, match=r'rule file: .*rules\.fifo is not a regular file'):
        load_rule_base(fifo)
