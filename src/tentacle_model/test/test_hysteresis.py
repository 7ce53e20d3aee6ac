"""Preisach models against exact references: a synthetic density and a hysteron-grid model."""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tentacle_model.forc_surface import forc_from_density
from tentacle_model.hysteresis import DualPreisachModel, ModelError, PreisachModel
from tentacle_model.model_files import load_model

NODES = np.arange(25.0, 64.0 + 1e-9, 3.0)  # the thesis's 14-node grid


def gaussian_density(a, b):
    """Return a smooth synthetic Preisach density (1/K^2), peaked near alpha 44, beta 36."""
    return 0.004 * np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0)


class HysteronGrid:
    """Exact reference: relays (alpha_r, beta_r) with weights, one per grid cell."""

    def __init__(self, nodes, forc):
        self.nodes = nodes
        n = len(nodes)
        self.alpha, self.beta, self.weight = [], [], []
        for p in range(n - 1):
            for q in range(p + 1):
                w = forc[p + 1, q] - forc[p, q] - forc[p + 1,
                                                       q + 1] + (forc[p, q + 1] if q + 1 <= p
                                                                 else 0.0)
                self.alpha.append(nodes[p + 1])
                self.beta.append(nodes[q])
                self.weight.append(w)
        self.alpha, self.beta, self.weight = map(np.array, (self.alpha, self.beta, self.weight))
        self.state = np.zeros(len(self.weight), dtype=bool)

    def update(self, t):
        self.state |= t >= self.alpha
        self.state &= ~(t <= self.beta)
        return float(self.weight[self.state].sum())


FORC = forc_from_density(NODES, gaussian_density)
STROKE = FORC[-1, 0]


def model(**kw):
    return PreisachModel.from_forc(NODES, NODES, FORC, **kw)


def test_saturation_values():
    m = model(offset=0.9)
    assert m.reset(20.0) == pytest.approx(0.9)
    assert m.update(70.0) == pytest.approx(0.9 + STROKE)
    assert m.update(10.0) == pytest.approx(0.9)


grid_history = st.lists(st.sampled_from(NODES.tolist()), min_size=1, max_size=40)


@settings(max_examples=150, deadline=None)
@given(grid_history, st.sampled_from(["bicubic", "density", "bilinear"]))
def test_grid_aligned_histories_match_the_hysteron_grid_exactly(history, interpolation):
    m = model(interpolation=interpolation)
    ref = HysteronGrid(NODES, FORC)
    for t in history:
        assert m.update(t) == pytest.approx(ref.update(t), abs=1e-12)


_G, _W = np.polynomial.legendre.leggauss(60)


def exact_forc(a, b):
    """
    Return F(a, b) of the continuous density.

    F(a, b) of the continuous density: Gauss–Legendre over the triangle b <= beta <= alpha <=
    a.
    """
    if a <= b:
        return 0.0
    beta = b + (_G + 1) / 2 * (a - b)
    wb = _W / 2 * (a - b)
    total = 0.0
    for bb, w in zip(beta, wb):
        alpha = bb + (_G + 1) / 2 * (a - bb)
        total += w * np.sum(_W / 2 * (a - bb) * gaussian_density(alpha, bb))
    return total


def exact_continuous(history):
    """Strain of the continuous density model on the staircase (eq. 2.15/2.17, exact F)."""
    m = model()
    out = []
    for t in history:
        m.update(t)
        s = m.extrema
        strain = 0.0
        for k in range(1, len(s), 2):
            m_prev, top = s[k - 1], s[k]
            m_next = s[k + 1] if k + 1 < len(s) else top
            strain += exact_forc(top, m_prev) - exact_forc(top, m_next)
        out.append(strain)
    return np.array(out)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(20.0, 70.0), min_size=2, max_size=25))
def test_off_grid_within_one_percent_of_the_stroke(history):
    m = model()
    predicted = np.array([m.update(t) for t in history])
    assert np.max(np.abs(predicted - exact_continuous(history))) < 0.01 * STROKE


def test_bicubic_interpolation_beats_the_thesis_bilinear():
    rng = np.random.default_rng(3)
    errors = {}
    for interpolation in ("bicubic", "bilinear"):
        m = model(interpolation=interpolation)
        hist = np.concatenate([[25.0], rng.uniform(25, 64, 200)])
        errors[interpolation] = np.max(np.abs(m.predict(hist) - exact_continuous(hist)))
    assert errors["bicubic"] < 0.3 * errors["bilinear"]


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(20.0, 70.0), min_size=1, max_size=30), st.floats(25.0, 64.0),
       st.floats(25.0, 64.0))
def test_wiping_out_and_return_point_memory(history, low, high):
    low, high = min(low, high), max(low, high)
    m = model()
    for t in history:
        m.update(t)
    m.update(low)
    m.update(high)  # reached rising: a reversal point once the input turns
    at_high = (m.strain(), m.extrema)
    m.update((low + high) / 2)
    m.update(high)  # closes the minor loop: back to the same point and state
    assert (m.strain(), m.extrema) == (pytest.approx(at_high[0], abs=1e-12), at_high[1])
    # Exceeding a stored maximum wipes it: the state equals that of the shorter history.
    ref = model()
    for t in history + [low, high + 1.0]:
        ref.update(t)
    m.update(high + 1.0)
    assert m.extrema == ref.extrema


@settings(max_examples=60, deadline=None)
@given(st.floats(26.0, 45.0), st.floats(0.5, 8.0), st.floats(46.0, 64.0), st.floats(46.0, 64.0))
def test_minor_loops_between_the_same_extrema_are_congruent(low, width, top_a, top_b):
    """
    Minor loops between the same extrema are congruent.

    Mayergoyz congruency: after different histories, the same input oscillation between
    the same extrema gives the same strain swing.
    """
    def swing(top):
        m = model()
        m.update(top)
        m.update(22.0 + (top - 46.0) / 4)  # different histories below the loop
        m.update(low)
        start = m.update(low + width)
        return m.update(low) - start, m.update(low + width) - start
    assert swing(top_a) == pytest.approx(swing(top_b), abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(20.0, 70.0), min_size=1, max_size=20), st.floats(0.0, 1.0))
def test_inverse_reaches_reachable_targets_and_leaves_the_state(history, fraction):
    m = model(offset=0.9)
    for t in history:
        m.update(t)
    before = (m.extrema, m.strain())
    detail = m.inverse_detail(0.9 + fraction * STROKE)
    assert (m.extrema, m.strain()) == before
    lo, hi = detail.reachable_min, detail.reachable_max
    target = 0.9 + fraction * STROKE
    probe = m.copy()
    reached = probe.update(detail.temperature_c)
    if lo <= target <= hi:
        assert abs(reached - target) < 0.005 * STROKE and not detail.clamped
    else:
        assert detail.clamped


def test_miso_interpolates_between_loads():
    m = PreisachModel.from_forc(NODES, NODES, np.stack([FORC, 2 * FORC]), loads_n=[2.0, 3.0],
                                offset=[1.0, 0.8])
    m.update(64.0, load_n=2.5)
    assert m.strain() == pytest.approx(0.5 * (1.0 + STROKE) + 0.5 * (0.8 + 2 * STROKE))
    assert m.strain(load_n=5.0) == pytest.approx(0.8 + 2 * STROKE)


def test_dual_with_identical_surfaces_is_the_classical_model_and_jumps_otherwise():
    classical = model(offset=0.9)
    dual = DualPreisachModel(model(offset=0.9), [FORC], [0.9 + STROKE])
    rng = np.random.default_rng(1)
    for t in rng.uniform(20, 70, 200):
        assert dual.update(t) == pytest.approx(classical.update(t), abs=1e-9)
    skewed = DualPreisachModel(model(offset=0.9),
                               [forc_from_density(NODES, lambda a,
                                                  b: gaussian_density(a + 4, b + 4))],
                               [0.9 + STROKE])
    skewed.reset(25.0)
    for t in np.linspace(25, 40, 30):
        e_heat = skewed.update(t)
    assert skewed.update(39.8) == pytest.approx(e_heat,
                                                abs=0.02 * STROKE)  # inside the 0.5 K turn band
    e_cool = skewed.update(39.4)
    assert abs(e_heat - e_cool) > 0.02 * STROKE  # the reversal jump of fig. 3.7


def test_bad_surfaces_and_files_are_refused(tmp_path):
    holey = FORC.copy()
    holey[5, 2] = np.nan
    with pytest.raises(ModelError, match=r"hole at alpha=40, beta=31"):
        PreisachModel.from_forc(NODES, NODES, holey)
    with pytest.raises(ModelError, match="same nodes"):
        PreisachModel.from_forc(NODES, NODES + 1, FORC)
    path = tmp_path / "m.json"
    model(offset=0.9).save(path)
    loaded = load_model(path)
    assert loaded.update(50.0) == pytest.approx(model(offset=0.9).update(50.0))
    path.write_text(path.read_text().replace('"version": 1', '"version": 7'))
    with pytest.raises(ModelError, match="version 7 is not supported"):
        load_model(path)
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "none.json")


def test_a_reversible_term_adds_a_line_and_the_inverse_still_reaches_the_transformation():
    plain, line = model(offset=0.9), model(offset=0.9)
    line.set_reversible([-2e-4], 25.0)  # thermal expansion: the strain falls as the wire heats
    history = np.array([22.0, 50.0, 38.0, 70.0, 30.0])
    assert np.allclose(line.predict(history) - plain.predict(history), -2e-4 * (history - 25.0))
    line.reset(25.0)
    low, high = line.saturation_strains()
    for target in np.linspace(low, high, 9)[1:-1]:
        result = line.inverse_detail(float(target))
        assert not result.clamped and result.predicted_strain == pytest.approx(target, abs=1e-6)
        probe = line.copy()
        assert probe.update(result.temperature_c) == pytest.approx(target, abs=1e-6)
    with pytest.raises(ModelError, match="one finite slope per load"):
        line.set_reversible([1e-4, 1e-4], 25.0)
    dual = DualPreisachModel(model(), [FORC], [STROKE])
    with pytest.raises(ModelError, match="classical"):
        dual.set_reversible([1e-4], 25.0)


def test_off_grid_within_one_percent_of_a_fine_hysteron_grid_of_a_narrow_niti_density():
    """
    Off the grid, within 1 % of a fine hysteron grid of a narrow NiTi density.

    A ridge as narrow as the 3 K grid (transformation spread 3 K, hysteresis widths 15 +- 3 K),
    against weighted relays every 0.1 K that the model knows only at its nodes.
    """
    spacing = 0.1
    centres = np.arange(NODES[0] + spacing / 2, NODES[-1], spacing)
    a, b = np.meshgrid(centres, centres, indexing="ij")
    keep = a > b
    a, b = a[keep], b[keep]
    weight = np.exp(-((a + b) / 2 - 44.0) ** 2 / 18.0
                    - ((a - b) - 15.0) ** 2 / 18.0) * spacing ** 2
    forc = np.full((NODES.size, NODES.size), np.nan)
    for i, top in enumerate(NODES):
        for j in range(i + 1):
            forc[i, j] = weight[(a <= top) & (b >= NODES[j])].sum()
    m = PreisachModel.from_forc(NODES, NODES, forc)
    rng = np.random.default_rng(2)
    for _ in range(4):
        history = np.concatenate([[20.0], rng.uniform(25.0, 64.0, 40)])
        on = np.zeros(weight.size, dtype=bool)
        exact = []
        for t in history:
            on |= t >= a
            on &= ~(t <= b)
            exact.append(weight[on].sum())
        m.reset(20.0)
        assert np.max(np.abs(m.predict(history) - np.array(exact))) < 0.01 * forc[-1, 0]
